"""The dω/dt estimators' stability against the loop delay: the linearised loop's poles
(hil/lab/estimator_study.py, written from the loop's timing, not from the simulation code) must
predict what the lockstep SIL does.

Numbers asserted come from outside the simulation: the closed-form characteristic polynomial of
a PI on a pure inertia, the unit circle, and inertia ratios the linearised model puts on either
side of its stability boundary (the SIL must then flip between bounded and oscillating TL).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hil.lab import estimator_study as es
from hil.session.config import open_session

# 5 s: at rest, ramp to 400 rpm, hold — long enough for an unstable mode (|z| ≈ 1.03–1.07 per
# tick, e-fold in 15–35 ticks) to reach the guard, short enough to stay fast
CYCLE = "description: short ramp and hold\npoints: [[0, 0], [0.5, 0], [3, 400], [5, 400]]\n"


@pytest.fixture(scope="module")
def cycle(tmp_path_factory):
    p = tmp_path_factory.mktemp("cycles") / "ramp_hold.yaml"
    p.write_text(CYCLE)
    return p


@pytest.fixture(scope="module")
def base(cycle):
    return open_session(cycle=str(cycle), mechanical=True)


@pytest.fixture(scope="module")
def lp(base):
    return es.loop_params(base)


def sil(base, estimator, delay, ratio=None, lp=None):
    jt = None if ratio is None else lp.jb / (lp.k * ratio)
    s = es.study_session(base, estimator, delay - 1, jt)
    return es.run_case(s, delay - 1)


def test_linear_model_reduces_to_pi_on_an_inertia(lp):
    # Jb = k·Jt and no friction or propeller slope: eq. 39 adds nothing, the bench is the speed
    # PI on Jb alone. Forward-Euler inertia ω+ = ω + β·T (β = dt/Jb), pi_step's order
    # T = −kp·ω + I + (−ki·dt·ω): z² − (2 − β(kp + ki·dt))·z + (1 − β·kp) = 0.
    p = dataclasses.replace(lp, fb=0.0, ft=0.0, dqp_domega=0.0).with_ratio(1.0)
    beta = p.dt / p.jb
    expected = np.sort_complex(np.roots([1.0, -(2 - beta * (p.kp + p.ki * p.dt)), 1 - beta * p.kp]))
    for est in es.ESTIMATORS:
        for d in (1, 3):
            ev = np.linalg.eigvals(es.loop_matrix(p, est, d))
            big = np.sort_complex(ev[np.argsort(-np.abs(ev))][:2])
            assert np.allclose(big, expected, atol=1e-9), (est, d)


def test_default_estimator_is_stable_at_one_tick_and_the_margin_shrinks_with_delay(base, lp):
    default = base.settings.emulation.estimator          # profiles/host.yaml
    assert es.pole_radius(lp, default, 1) < 1.0
    # the bench of the profiles is inside both estimators' stability regions at 1..5 ticks
    for est in es.ESTIMATORS:
        radii = [es.pole_radius(lp, est, d) for d in es.DELAYS]
        assert max(radii) < 1.0
        assert all(b > a for a, b in zip(radii, radii[1:])), (est, radii)   # closer with delay
    # and each boundary moves toward the bench as the delay grows: the model form fails for
    # light ships (ratio above its boundary), the derivative form for heavy ones (below it)
    model = [es.critical_ratio(lp, "model", d) for d in es.DELAYS]
    deriv = [es.critical_ratio(lp, "derivative", d) for d in es.DELAYS]
    assert all(b < a for a, b in zip(model, model[1:])) and model[-1] > lp.inertia_ratio
    assert all(b > a for a, b in zip(deriv, deriv[1:])) and deriv[-1] < lp.inertia_ratio


def test_default_at_one_tick_follows_the_reference_with_a_quiet_load(base):
    m = sil(base, base.settings.emulation.estimator, 1)
    assert m["completed"] and not m["failed"]
    assert m["speed_max_pct"] < 1.0                                  # the 1 % band
    assert m["dtl_rms_Nm"] < 0.25 * m["slew_per_tick_Nm"]
    assert m["guard_ticks"] <= 0.001 * m["run_ticks"]
    assert es.verdict(m) == "stable"


@pytest.mark.parametrize("estimator", es.ESTIMATORS)
def test_sil_oscillates_where_the_poles_leave_the_unit_circle(base, lp, estimator):
    # an inertia ratio midway (geometrically) between the analytic boundaries for 1 and 4 ticks
    r1, r4 = (es.critical_ratio(lp, estimator, d) for d in (1, 4))
    ratio = math.sqrt(r1 * r4)
    p = lp.with_ratio(ratio)
    assert es.pole_radius(p, estimator, 1) < 1.0 < es.pole_radius(p, estimator, 4)
    quiet, ringing = sil(base, estimator, 1, ratio, lp), sil(base, estimator, 4, ratio, lp)
    assert es.verdict(quiet) == "stable" and es.verdict(ringing) == "unstable"
    # (the quiet derivative run is not silent: it amplifies the 0.1 rpm speed quantum by
    # (k·Jt − Jb)·α/dt, a few 10 mN·m per tick for this heavy ship)
    assert ringing["dtl_rms_Nm"] > 5 * quiet["dtl_rms_Nm"]
    # the growing mode runs into the guard's slew limit: a limit cycle the guard keeps cutting
    assert ringing["guard_ticks"] > 0.1 * ringing["run_ticks"] > 100 * max(1, quiet["guard_ticks"])
