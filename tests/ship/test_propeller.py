"""hil.ship.propeller: B-series polynomials, Reynolds correction, loads on the (n, Va) plane."""

import math
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.config import build
from hil.errors import ConfigError
from hil.ship.propeller import (KQ_TERMS, KT_TERMS, PropellerParams, efficiency, open_water,
                                propeller_loads, reynolds_correction)

DATA = Path(__file__).parent / "data" / "wageningen_bemt.txt"
B480 = PropellerParams(D=0.9, Z=4, pd=0.9, ae_a0=0.8, rho=1025.0)  # Table I of the paper


def independent_table():
    """The jonny-dc/BEMT transcription of Bernitsas et al. 1981 (tests/ship/data)."""
    rows = {"KT": [], "KQ": []}
    for line in DATA.read_text().splitlines():
        if line.startswith("K"):
            name, c, *e = line.split()
            rows[name].append((c, *map(int, e)))
    return rows


def brute_force(rows, J, pd, ae, z):
    """Σ C J^s (P/D)^t (Ae/A0)^u Z^v term by term, as eq. 4-5 are written."""
    return sum(float(c) * J ** s * pd ** t * ae ** u * z ** v for c, s, t, u, v in rows)


def test_coefficients_match_an_independent_transcription_digit_by_digit():
    rows = independent_table()
    assert len(rows["KT"]) == 39 and len(rows["KQ"]) == 47
    for ours, theirs in ((KT_TERMS, rows["KT"]), (KQ_TERMS, rows["KQ"])):
        assert [(Decimal(repr(c)), *e) for c, *e in ours] == \
               [(Decimal(c), *e) for c, *e in theirs]


@settings(max_examples=60, deadline=None)
@given(z=st.integers(2, 7), pd=st.floats(0.5, 1.4), ae=st.floats(0.3, 1.05),
       frac=st.floats(0.0, 1.0))
def test_compiled_cubic_equals_the_term_by_term_sum(z, pd, ae, frac):
    rows = independent_table()
    p = PropellerParams(D=1.0, Z=z, pd=pd, ae_a0=ae)
    J = frac * p.j0
    kt, kq = open_water(p, J)
    assert kt == pytest.approx(brute_force(rows["KT"], J, pd, ae, z), abs=1e-12)
    assert kq == pytest.approx(brute_force(rows["KQ"], J, pd, ae, z), abs=1e-12)


def test_zero_thrust_advance_ratio():
    rows = independent_table()
    assert brute_force(rows["KT"], B480.j0, 0.9, 0.8, 4) == pytest.approx(0.0, abs=1e-12)
    J = np.linspace(0.0, B480.j0, 200)[:-1]
    assert np.all(open_water(B480, J)[0] > 0.0)


def test_design_note_steady_state_check_values():
    """docs/calibration.md (worked from the Bernitsas 1981 table): B4-80, P/D 0.9,
    D 0.9 m, ρ 1025, a hull with Rt ∝ Vs² giving 27 kN at 10 kt, w = 0.2, t = 0, 850 rpm:
    11.7 kt, Tp = Rt ≈ 37 kN, Qp ≈ 4.9 kN·m, Pa ≈ 434 kW, Pe ≈ 224 kW, Pe/Pa ≈ 0.52."""
    from scipy.optimize import brentq
    kn = 1852.0 / 3600.0
    c = 27e3 / (10 * kn) ** 2
    omega = 850 * 2 * math.pi / 60
    vs = brentq(lambda v: propeller_loads(B480, omega, 0.8 * v)[0] - c * v * v, 0.1, 20.0)
    tp, qp = propeller_loads(B480, omega, 0.8 * vs)
    pa, pe = omega * qp, c * vs ** 3
    assert vs / kn == pytest.approx(11.7, abs=0.05)
    assert tp == pytest.approx(37e3, abs=500)
    assert qp == pytest.approx(4.9e3, abs=50)
    assert pa == pytest.approx(434e3, abs=1e3)  # the note's "≈": within 1 kW
    assert pe == pytest.approx(224e3, abs=1e3)
    assert pe / pa == pytest.approx(0.52, abs=0.005)


def test_loads_are_eq_1_and_2_in_the_first_quadrant():
    rows = independent_table()
    n, J = 12.0, 0.5
    tp, qp = propeller_loads(B480, 2 * math.pi * n, J * n * 0.9)
    assert tp == pytest.approx(brute_force(rows["KT"], J, 0.9, 0.8, 4) * 1025 * 0.9 ** 4 * n * n,
                               rel=1e-12)
    assert qp == pytest.approx(brute_force(rows["KQ"], J, 0.9, 0.8, 4) * 1025 * 0.9 ** 5 * n * n,
                               rel=1e-12)


def test_efficiency_is_eq_3_and_zero_outside_the_propulsive_range():
    rows = independent_table()
    J = 0.6
    kt, kq = (brute_force(rows[k], J, 0.9, 0.8, 4) for k in ("KT", "KQ"))
    assert efficiency(B480, J) == pytest.approx(J * kt / (2 * math.pi * kq), rel=1e-12)
    assert efficiency(B480, -0.1) == 0.0 and efficiency(B480, B480.j0 + 0.1) == 0.0
    assert np.all(np.isfinite(efficiency(B480, np.linspace(-2, 5, 101))))


def test_locked_propeller_is_the_documented_four_quadrant_coefficient():
    """Shaft stopped with way on: CT* = T/(½ρVa²A0) = ct_locked, CQ* = Q/(½ρVa²A0 D) = cq_locked
    (definitions of the four-quadrant coefficients at β = ±90°); drag opposes the flow."""
    for va in (3.0, -3.0):
        tp, qp = propeller_loads(B480, 0.0, va)
        q_a0 = 0.5 * 1025 * va * va * math.pi * 0.9 ** 2 / 4
        sign = math.copysign(1.0, va)
        assert tp / q_a0 == pytest.approx(sign * B480.ct_locked, rel=1e-12)
        assert qp / (q_a0 * 0.9) == pytest.approx(sign * B480.cq_locked, rel=1e-12)
        assert tp * va < 0.0  # drag against the flow
    assert propeller_loads(B480, 0.0, 0.0) == (0.0, 0.0)


def test_windmilling_past_zero_thrust_gives_drag_and_driving_torque():
    kt, kq = open_water(B480, np.linspace(B480.j0, 5.0, 200)[1:])
    assert np.all(kt < 0.0)
    assert np.all(np.diff(kq) < 0.0) and kq[-1] < 0.0  # torque changes sign once: windmilling


def test_reynolds_correction_vanishes_at_the_polynomials_own_reynolds_number():
    """Oosterveld & van Oossanen fitted the base polynomials at Rn = 2·10⁶, so ΔK(2·10⁶) must be
    ~0: well under 1 % of KT and of KQ for B4-80 P/D 0.9 (a wrong power of log Rn in the
    −0.0000276305 term would give ~4·10⁻³ here)."""
    J = np.linspace(0.0, B480.j0, 50)
    kt, kq = open_water(B480, J)
    dkt, dkq = reynolds_correction(B480, J, 2e6)
    assert np.max(np.abs(dkt)) < 0.01 * np.min(kt[J < 0.8])
    assert np.max(np.abs(dkq)) < 0.01 * np.min(kq)


def test_reynolds_correction_at_higher_rn_lowers_torque():
    """A larger Reynolds number means thinner boundary layers and lower blade friction: KQ drops
    (the trend of Oosterveld & van Oossanen's Fig. of Rn effect)."""
    p = PropellerParams(D=0.9, Z=4, pd=0.9, ae_a0=0.8, reynolds_correction=True,
                        reynolds_number=1e8)
    J = np.linspace(0.1, 0.8, 8)
    assert np.all(open_water(p, J)[1] < open_water(B480, J)[1])


finite = st.floats(-300.0, 300.0, allow_nan=False) | st.sampled_from([0.0, -0.0, 1e-300, -1e-9])
speed = st.floats(-25.0, 25.0, allow_nan=False) | st.sampled_from([0.0, -0.0, 1e-300, -1e-9])


@settings(max_examples=300, deadline=None)
@given(omega=finite, va=speed)
def test_loads_are_finite_odd_and_scalar_matches_array(omega, va):
    tp, qp = propeller_loads(B480, omega, va)
    assert math.isfinite(tp) and math.isfinite(qp)
    tm, qm = propeller_loads(B480, -omega, -va)
    assert tm == pytest.approx(-tp, rel=1e-12, abs=1e-9)
    assert qm == pytest.approx(-qp, rel=1e-12, abs=1e-9)
    ta, qa = propeller_loads(B480, np.array([omega]), np.array([va]))
    assert ta[0] == pytest.approx(tp, rel=1e-12, abs=1e-9)
    assert qa[0] == pytest.approx(qp, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("omega, va", [
    (80.0, B480.j0 * 80 / (2 * math.pi) * 0.9),  # J = J0
    (80.0, 0.0),                                # J = 0
    (0.0, 4.0), (0.0, -4.0), (0.0, 0.0),       # shaft stopped
])
def test_loads_are_continuous_across_the_model_boundaries(omega, va):
    tp, qp = propeller_loads(B480, omega, va)
    for d_omega, d_va in ((1e-7, 0), (-1e-7, 0), (0, 1e-7), (0, -1e-7)):
        t2, q2 = propeller_loads(B480, omega + d_omega, va + d_va)
        assert abs(t2 - tp) < 1e-2 and abs(q2 - qp) < 1e-3


@pytest.mark.parametrize("key, value, message", [
    ("pd", 1.6, "pd: expected <= 1.4, got 1.6"),
    ("pd", 0.4, "pd: expected >= 0.5, got 0.4"),
    ("Z", 8, "Z: expected <= 7, got 8"),
    ("ae_a0", 1.2, "ae_a0: expected <= 1.05, got 1.2"),
    ("D", -0.9, "D: expected >= 0.05 m, got -0.9"),
])
def test_parameters_outside_the_polynomial_range_are_config_errors(key, value, message):
    data = {"D": 0.9, "Z": 4, "pd": 0.9, "ae_a0": 0.8} | {key: value}
    with pytest.raises(ConfigError, match=message):
        build(PropellerParams, data, "ship.yaml", "propeller")
