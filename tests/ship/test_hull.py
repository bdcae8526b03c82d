"""hil.ship.hull: ITTC-1957 friction, wave coefficient curve, towing-tank table, symmetry."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import PchipInterpolator

from hil.config import build
from hil.errors import ConfigError
from hil.ship.hull import (HullParams, effective_power, ittc57_cf, resistance,
                           resistance_parts)
from hil.ship.profile import load_ship

KN = 1852.0 / 3600.0
SHIP_HULL = load_ship().hull  # profiles/ship.yaml


def hull(**kw):
    data = {"length_m": 25.0, "wetted_area_m2": 250.0, "rho": 1025.0, "nu": 1.0e-6,
            "cw_curve": [[0.0, 0.0]]} | kw
    return build(HullParams, data, "test.yaml", "hull")


def test_ittc57_line_at_a_hand_computed_reynolds_number():
    # Vs = 4 m/s, L = 25 m, ν = 1e-6 m²/s: Rn = 1e8, log10 Rn = 8, Cf = 0.075 / 6² = 0.0020833…
    assert ittc57_cf(1e8) == pytest.approx(0.075 / 36, rel=1e-15)
    # Rf = ½ ρ S Cf V² = 0.5 · 1025 · 250 · (0.075/36) · 16 = 4270.8333… N; no wave term (Cw = 0)
    h = hull()
    assert resistance(h, 4.0) == pytest.approx(4270.833333333333, rel=1e-12)
    assert resistance_parts(h, 4.0).rf == pytest.approx(4270.833333333333, rel=1e-12)


def test_wave_term_is_eq_11_with_the_tabulated_coefficient():
    h = hull(cw_curve=[[0.0, 0.003], [1.0, 0.003]])
    v = 5.0
    parts = resistance_parts(h, v)
    assert parts.rw == pytest.approx(0.5 * 1025 * 250 * 0.003 * v * v, rel=1e-12)
    assert resistance(h, v) == pytest.approx(parts.rf + parts.rw, rel=1e-12)


def test_cw_curve_is_pchip_interpolated_against_froude_number():
    h = SHIP_HULL
    fn = np.linspace(0.0, 0.5, 301)
    cw_ref = PchipInterpolator([p[0] for p in h.cw_curve], [p[1] for p in h.cw_curve])(fn)
    vs = fn * math.sqrt(9.80665 * h.length_m)
    q = 0.5 * h.rho * h.wetted_area_m2 * vs ** 2
    assert np.allclose(resistance_parts(h, vs).rw, q * cw_ref, rtol=1e-12, atol=1e-9)
    scalar = [resistance_parts(h, float(v)).rw for v in vs[::30]]
    assert np.allclose(scalar, (q * cw_ref)[::30], rtol=1e-12, atol=1e-9)


def test_towing_tank_table_passes_through_its_points_and_stays_quadratic_outside():
    table = [[4.0, 2000.0], [8.0, 9000.0], [10.0, 26000.0]]
    h = hull(cw_curve=[], towing_tank=table)
    for kt, rt in table:
        assert resistance(h, kt * KN) == pytest.approx(rt, rel=1e-12)
    # beyond the ends Rt/Vs² is held: Rt = Rt_end (V/V_end)²
    assert resistance(h, 12 * KN) == pytest.approx(26000 * (12 / 10) ** 2, rel=1e-12)
    assert resistance(h, 2 * KN) == pytest.approx(2000 * (2 / 4) ** 2, rel=1e-12)


def test_air_resistance_is_eq_12_when_switched_on():
    h0, h1 = hull(), hull(air_ca=0.8, air_area_m2=30.0)
    v = 5.0
    assert resistance(h1, v) - resistance(h0, v) == pytest.approx(0.5 * 1.225 * 30 * 0.8 * 25)
    assert resistance_parts(h0, v).ra == 0.0  # off by default, as the paper


@settings(max_examples=200, deadline=None)
@given(v=st.floats(-20.0, 20.0, allow_nan=False) | st.sampled_from([0.0, -0.0, 1e-300]))
def test_resistance_opposes_motion_is_finite_and_scalar_matches_array(v):
    h = SHIP_HULL
    rt = resistance(h, v)
    assert math.isfinite(rt)
    assert rt * v >= 0.0 and resistance(h, -v) == -rt
    assert float(resistance(h, np.array([v]))[0]) == pytest.approx(rt, rel=1e-12, abs=1e-12)
    assert effective_power(h, v) >= 0.0


def test_resistance_is_zero_at_rest_and_rises_with_speed():
    h = SHIP_HULL
    assert resistance(h, 0.0) == 0.0
    rt = resistance(h, np.linspace(0.0, 8.0, 400))
    assert np.all(np.diff(rt) > 0.0)


@pytest.mark.parametrize("kw, message", [
    ({"cw_curve": []}, "give exactly one of cw_curve"),
    ({"towing_tank": [[5.0, 3000.0]]}, "give exactly one of cw_curve"),
    ({"cw_curve": [[0.2, 0.001], [0.1, 0.002]]}, "must increase strictly"),
    ({"cw_curve": [[0.1, -0.001]]}, r"cw_curve\[0\]\[1\]: expected >= 0"),
    ({"nu": 0.0}, "hull.nu: expected >= 2.5e-07"),
])
def test_hull_table_errors_are_config_errors(kw, message):
    with pytest.raises(ConfigError, match=message):
        hull(**kw)
