"""Open phases in the mechanical mode against the electrical model and the eq. 32 algebra.

The electrical model (substeps, PIs, VSI, machine) is the independent computation here: the
mechanical mode must give its torque limit after reconfiguration, its mean torque before it, and
a ripple of its size; the stated tolerances are the measured differences (docs/kernel.md) with
a margin.
"""

import dataclasses
import math

import numpy as np
import pytest

from hil.bench.model import BenchCommand, BenchModel
from hil.machines.current_refs import torque_capability
from hil.machines.drive import DriveMode

from hil.bench.profile import load_bench

P = load_bench()
W = P.pmsm.omega_rated
MECH = BenchModel(dataclasses.replace(P, electrical=False), 1e-3)
ELEC = BenchModel(P, 1e-3)


def _steady(model, cmd, mask, warm=2000, faulted=1000, skip=300):
    s = model.reset()
    for _ in range(warm):
        s, _ = model.step(s, dataclasses.replace(cmd, ftc_enable=False))
    torque, speed = [], []
    for k in range(faulted):
        s, fb = model.step(s, cmd, mask)
        if k >= skip:
            torque.append(fb.drive.torque)
            speed.append(fb.drive.speed)
    return fb, np.array(torque), np.array(speed)


@pytest.mark.parametrize("mask", [1, 5])
def test_reconfigured_torque_limit_and_no_ripple(mask):
    # speed reference far above reach: the speed PI saturates at the drive's torque limit,
    # which after reconfiguration is the eq. 32 capability at the phase-current limit
    cap = torque_capability(P.pmsm, P.drive.i_max, mask)
    cmd = BenchCommand(speed_ref=W, tl_ref=P.pmsm.torque_rated, drive_enable=True,
                       load_enable=True, ftc_enable=True)
    fb, torque, _ = _steady(MECH, cmd, mask)
    assert fb.drive.state is DriveMode.FTC and fb.drive.ftc_active
    assert np.allclose(torque, min(cap, P.drive.torque_limit), rtol=1e-12)
    # the electrical drive, same command: same mean torque (its ripple after reconfiguration
    # is < 5 %: docs/measurements/torque-ripple.md)
    _, t_elec, _ = _steady(ELEC, cmd, mask)
    assert math.isclose(t_elec.mean(), cap, rel_tol=0.02)


@pytest.mark.parametrize("frac, tl, mask", [(0.5, 1.0, 1), (0.8, 1.4, 1), (0.5, 1.0, 5)])
def test_ripple_before_reconfiguration_as_the_electrical_model_gives_it(frac, tl, mask):
    # the paper's first fault test runs at 500 rpm, ~0.35 p.u.; healthy loops, phase(s) open
    cmd = BenchCommand(speed_ref=frac * W, tl_ref=tl, drive_enable=True, load_enable=True)
    fb_m, t_m, w_m = _steady(MECH, cmd, mask)
    _, t_e, w_e = _steady(ELEC, cmd, mask)
    assert fb_m.drive.state is DriveMode.DEGRADED
    assert math.isclose(t_m.mean(), t_e.mean(), rel_tol=0.01)
    assert math.isclose(t_m.std(), t_e.std(), rel_tol=0.15)      # measured: 7–9 % here
    assert math.isclose(np.ptp(w_m), np.ptp(w_e), rel_tol=0.25)  # speed ripple, measured 11–18 %
    assert t_m.std() > 0.2 * tl                                    # it does ripple


def test_ripple_table_reproduces_the_electrical_drive_at_a_grid_speed():
    # at a grid speed the fitted waveform is the electrical torque itself (6 harmonics)
    table = MECH.ripple_table(1)
    w = table.speeds[3]
    theta, torque = MECH._degraded_samples(1, w, 0.3)
    fitted = 0.3 * np.array([table.shape(table.coef[3], th) for th in theta])
    assert np.abs(fitted - torque).max() < 0.03 * np.ptp(torque)
