"""The 5-phase drive: fast paths against the reference path, the discretised plant against
eq. 13 integrated by scipy, the torque-ripple targets (docs/design/architecture.md) and the
fault sequence."""

import math

import numpy as np
from scipy.integrate import solve_ivp

from hil.machines.current_refs import torque_capability
from hil.machines.drive import DriveControlParams, DriveMode, DriveModel, ThermalParams
from hil.machines.pmsm import PMSMParams, natural_derivative
from hil.machines.ripple import torque_ripple

M = PMSMParams()
H, N = 1e-4, 10
D = DriveModel(M, DriveControlParams(), ThermalParams(), 0.0095, 0.0044, H, N)
W = M.omega_rated


def _run(mask, ftc, t_ref, ticks, reference):
    x = D.reset()
    out = []
    for k in range(ticks):
        x, o = D.tick(x, 0.0, True, ftc, mask, W, 0.0, W * k * N * H, torque_ref=t_ref,
                      reference_path=reference)
        out.extend(o.torque)
    return x, np.array(out)


def test_fast_paths_equal_the_reference_path():
    # Healthy: complex d–q planes with the exact response to the turning back-EMF, against the
    # natural-frame matrix-exponential plant with a midpoint back-EMF (second order: the two
    # differ by O((3·ωe·h)²) ≈ 1e-3 relative during the transient, not in steady state).
    xf, tf = _run(0, False, M.torque_rated, 60, reference=False)
    xr, tr = _run(0, False, M.torque_rated, 60, reference=True)
    xh = xf
    assert np.allclose(tf, tr, atol=1e-3 * M.torque_rated)
    assert np.allclose(tf[-50:], tr[-50:], atol=1e-9)
    # FTC: the closed loop unrolled over a tick vs substep-by-substep pi_step: same arithmetic.
    for mask, t in ((1, 2.0), (5, 1.8)):
        xf, tf = _run(mask, True, t, 60, reference=False)
        xr, tr = _run(mask, True, t, 60, reference=True)
        assert np.allclose(tf, tr, atol=1e-9)
        assert np.allclose(xf.i, xr.i, atol=1e-9)
        # and the fast path did run (no limit reached in this steady state)
        assert D._tick_ftc_fast(xf.i, xf.nat_int, t, W, W * 60 * N * H, mask) is not None
    assert D._tick_healthy(xh.i, xh.dq_int, M.torque_rated, W, W * 60 * N * H) is not None


def test_discretised_open_phase_plant_matches_eq13_integrated():
    # Constant pole voltages, standstill (no EMF), phase a open: ZOH is exact here.
    idx, ad, bd, _ = D._plants[1]
    u = np.array([0.0, 12.0, -3.0, 7.0, -16.0])
    i0 = np.array([0.0, 1.0, -0.5, 0.2, -0.7])
    sol = solve_ivp(lambda t, i: natural_derivative(M, i, u, 0.0, 0.0, 1)[0], (0, H), i0,
                    rtol=1e-12, atol=1e-14)
    step = np.array(ad) @ i0[list(idx)] + np.array(bd) @ u[list(idx)]
    assert np.allclose(step, sol.y[list(idx), -1], atol=1e-10)


def test_healthy_ripple_below_2_percent_at_rated_point():
    r = torque_ripple(D, M.torque_rated, W)
    assert r.ripple < 0.02                               # target: healthy ripple < 2 %
    assert math.isclose(r.mean, M.torque_rated, rel_tol=0.02)


def test_open_phases_before_and_after_reconfiguration():
    healthy = torque_ripple(D, M.torque_rated, W)
    for mask in (1, 5):                                  # phase 1 open; phases 1 and 3 open
        before = torque_ripple(D, M.torque_rated, W, mask, ftc=False)
        assert before.ripple > 0.10 and before.ripple > 10 * healthy.ripple
        t_ok = torque_capability(M, D.ctrl.i_max, mask)  # the current-limit derating
        assert t_ok < M.torque_rated
        after = torque_ripple(D, t_ok, W, mask, ftc=True)
        assert abs(after.mean - t_ok) < 0.02 * t_ok      # target: mean within 2 %
        assert after.ripple < 0.05                       # target: ripple < 5 %
        assert after.peak_current <= D.ctrl.i_max * 1.01


def test_open_phase_carries_no_current_and_modes_follow_the_inputs():
    x = D.reset()
    seq = [(0, False, DriveMode.RUN), (1, False, DriveMode.DEGRADED), (1, True, DriveMode.FTC)]
    k = 0
    for mask, ftc, mode in seq:
        for _ in range(20):
            x, _ = D.tick(x, 0.0, True, ftc, mask, W, 0.0, W * k * N * H, torque_ref=1.5)
            k += 1
            assert x.mode is mode
            assert abs(sum(x.i)) < 1e-9
            if mask:
                assert x.i[0] == 0.0
    x, _ = D.tick(x, 0.0, False, True, 1, W, 0.0, 0.0)
    assert x.mode is DriveMode.OFF and x.i == (0.0,) * 5


def test_torque_limit_after_reconfiguration_is_the_capability():
    x = D.reset()
    x, _ = D.tick(x, 0.0, True, True, 1, W, 0.0, 0.0, torque_ref=10.0)
    assert math.isclose(x.t_ref, torque_capability(M, D.ctrl.i_max, 1), rel_tol=1e-9)
    x, _ = D.tick(D.reset(), 0.0, True, False, 0, W, 0.0, 0.0, torque_ref=10.0)
    assert x.t_ref == D.ctrl.torque_limit
