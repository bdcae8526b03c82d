"""Hull resistance Rt(Vs) (paper eq. 9-12): friction + waves (+ air, off by default).

Two ways to give the hull, chosen by which table the profile fills:

* coefficients (the paper's form): Rf = ½ ρ S Cf Vs² with Cf from the ITTC-1957 model-ship
  correlation line at the actual Reynolds number, Cf = 0.075 / (log10 Rn − 2)², Rn = Vs L / ν;
  Rw = ½ ρ S Cw Vs² with Cw interpolated in a (Fn, Cw) table, Fn = Vs / √(g L);
* a towing-tank table (speed, Rt): Rt / Vs² is interpolated in speed, so Rt keeps its
  quadratic shape between points and near zero; Rf is still the ITTC line and Rw is reported as
  the residuary part Rt − Rf.

Tables are interpolated by monotone piecewise-cubic Hermite (PCHIP, Fritsch-Carlson slopes as
scipy's PchipInterpolator): no overshoot between points, and Rt(Vs) has no kinks, so the
simulation sees a smooth resistance. Outside a table the end value is held (Cw, or Rt/Vs²).

Ra = ½ ρair A Ca Vs² is added when Ca and A are not zero (the paper leaves it out: 2-3 % of the
total at most, its §II.B.2).

Resistance opposes motion: Rt(−Vs) = −Rt(Vs), Rt(0) = 0. Below Rn = 10⁵ (a few mm/s) Cf is held
at its Rn = 10⁵ value: the ITTC line diverges at Rn = 100 and is meant for turbulent flow.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from hil.config import bounds, param
from hil.units import KNOT_M_S

# plain floats take the per-tick path; a tuple, built once (a union is rebuilt per call)
_SCALAR = (float, int)

__all__ = ["HullParams", "ResistanceParts", "resistance", "resistance_parts", "ittc57_cf",
           "froude_number", "effective_power"]

G = 9.80665  # standard gravity, m/s²
RN_MIN = 1.0e5  # below this the ITTC-1957 line is not used (held constant)


@dataclass(frozen=True)
class HullParams:
    """Resistance data of the hull; one of ``cw_curve`` and ``towing_tank`` must be given."""

    length_m: float = param(unit="m", ge=1.0, le=500.0,
                            doc="waterline length for Rn and Fn; 1-500 m: a tank model to the longest ships")
    wetted_area_m2: float = param(unit="m^2", ge=0.1, le=1e5,
                                  doc="wetted surface S; 0.1-100 000 m²: a tank model to the largest ships")
    rho: float = param(1025.0, unit="kg/m^3", ge=950.0, le=1250.0,
                       doc="water density; liquid water, hot fresh (958) to Dead Sea brine (1240)")
    nu: float = param(1.19e-6, unit="m^2/s", ge=2.5e-7, le=2e-6,
                      doc="kinematic viscosity of the water; liquid water from 100 °C to 0 °C")
    cw_curve: tuple[tuple[float, float], ...] = param(
        (), items=(bounds(ge=0, le=2.0), bounds(ge=0, le=0.1)),
        doc="wave-resistance coefficient: [[Fn, Cw], ...], Fn increasing; Fn up to 2 (planing "
            "beyond), Cw up to 0.1 (ten times a displacement hull's main hump)")
    towing_tank: tuple[tuple[float, float], ...] = param(
        (), items=(bounds(unit="kt", ge=0, le=100.0), bounds(unit="N", ge=0, le=1e8)),
        doc="alternative: [[speed kt, Rt N], ...], speed increasing, > 0; up to 100 kt and "
            "100 MN (some twenty times the largest ship's resistance)")
    air_ca: float = param(0.0, ge=0, le=2.0,
                          doc="aerodynamic drag coefficient Ca (0: off, as the paper); a flat plate is ~1.2")
    air_area_m2: float = param(0.0, unit="m^2", ge=0, le=1e4,
                               doc="frontal area above water A; 10 000 m²: beyond the largest ships")
    air_rho: float = param(1.225, unit="kg/m^3", ge=0.5, le=1.5,
                           doc="air density; 0.5-1.5: from high altitude to −40 °C at sea level")
    # compiled in __post_init__
    _x: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _y: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _d: tuple[float, ...] = field(init=False, repr=False, compare=False)  # PCHIP slopes
    # the per-tick path's constants: ½ρ, √(g L) and ½ ρair A Ca (the same operations, in the
    # same order, as written out in resistance(), so the values are bit for bit the same)
    _half_rho: float = field(init=False, repr=False, compare=False)
    _sqrt_gl: float = field(init=False, repr=False, compare=False)
    _air: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if bool(self.cw_curve) == bool(self.towing_tank):
            raise ValueError("give exactly one of cw_curve (Fn, Cw) and towing_tank (kt, N)")
        if self.cw_curve:
            xs = tuple(fn for fn, _ in self.cw_curve)
            ys = tuple(cw for _, cw in self.cw_curve)
            what = "cw_curve Froude numbers"
        else:
            if any(kt <= 0.0 for kt, _ in self.towing_tank):
                raise ValueError("towing_tank speeds must be > 0 kt")
            xs = tuple(kt * KNOT_M_S for kt, _ in self.towing_tank)
            ys = tuple(rt / v ** 2 for (_, rt), v in zip(self.towing_tank, xs))
            what = "towing_tank speeds"
        if any(b <= a for a, b in zip(xs, xs[1:])):
            raise ValueError(f"{what} must increase strictly")
        if len(xs) == 1:
            slopes = (0.0,)
        else:  # scipy only here, when a profile is built: its import is most of a --help's time
            from scipy.interpolate import PchipInterpolator
            slopes = tuple(float(d) for d in PchipInterpolator(xs, ys).derivative()(xs))
        object.__setattr__(self, "_x", xs)
        object.__setattr__(self, "_y", ys)
        object.__setattr__(self, "_d", slopes)
        object.__setattr__(self, "_half_rho", 0.5 * self.rho)
        object.__setattr__(self, "_sqrt_gl", math.sqrt(G * self.length_m))
        object.__setattr__(self, "_air", 0.5 * self.air_rho * self.air_area_m2 * self.air_ca)


class ResistanceParts(NamedTuple):
    rf: Any  # friction (eq. 10) [N]
    rw: Any  # waves (eq. 11), or the residuary part of a towing-tank Rt [N]
    ra: Any  # air (eq. 12) [N]


def ittc57_cf(rn: Any) -> Any:
    """ITTC-1957 friction line Cf = 0.075 / (log10 Rn − 2)², Rn held at ≥ 10⁵."""
    if isinstance(rn, _SCALAR):
        return 0.075 / (math.log10(max(rn, RN_MIN)) - 2.0) ** 2
    return 0.075 / (np.log10(np.maximum(rn, RN_MIN)) - 2.0) ** 2


def froude_number(h: HullParams, vs: Any) -> Any:
    return vs / math.sqrt(G * h.length_m)


def _interp(h: HullParams, x: float) -> float:
    """Cubic Hermite between table points with the PCHIP slopes; ends held."""
    xs, ys = h._x, h._y
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x)
    x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
    dx = x1 - x0
    u = (x - x0) / dx
    d0, d1 = h._d[i - 1] * dx, h._d[i] * dx
    return y0 + u * (d0 + u * (3.0 * (y1 - y0) - 2.0 * d0 - d1 + u * (d0 + d1 - 2.0 * (y1 - y0))))


def _interp_array(h: HullParams, x: np.ndarray) -> np.ndarray:
    xs, ys, ds = (np.asarray(a) for a in (h._x, h._y, h._d))
    if len(xs) == 1:
        return np.full_like(x, ys[0])
    xc = np.clip(x, xs[0], xs[-1])
    i = np.clip(np.searchsorted(xs, xc, side="right"), 1, len(xs) - 1)
    x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
    dx = x1 - x0
    u = (xc - x0) / dx
    d0, d1 = ds[i - 1] * dx, ds[i] * dx
    return y0 + u * (d0 + u * (3.0 * (y1 - y0) - 2.0 * d0 - d1 + u * (d0 + d1 - 2.0 * (y1 - y0))))


def resistance(h: HullParams, vs: Any) -> Any:
    """Total resistance Rt [N] at ship speed Vs [m/s] (float or array), signed like Vs."""
    if isinstance(vs, _SCALAR):
        v = abs(vs)
        q = h._half_rho * v * v                       # ½ ρ v²
        if h.cw_curve:
            rn = max(v * h.length_m / h.nu, RN_MIN)
            cf = 0.075 / (math.log10(rn) - 2.0) ** 2
            rt = q * h.wetted_area_m2 * (cf + _interp(h, v / h._sqrt_gl))   # Fn = v / √(g L)
        else:
            rt = _interp(h, v) * v * v
        if h.air_ca:
            rt += h._air * v * v                      # ½ ρair A Ca v²
        return rt if vs >= 0 else -rt
    return sum(resistance_parts(h, vs))


def resistance_parts(h: HullParams, vs: Any) -> ResistanceParts:
    """(Rf, Rw, Ra) [N], each signed like Vs; Rf + Rw + Ra = Rt (eq. 9)."""
    vs = np.asarray(vs, dtype=float)
    v, sign = np.abs(vs), np.sign(vs)
    q = 0.5 * h.rho * v * v
    rf = q * h.wetted_area_m2 * ittc57_cf(v * h.length_m / h.nu)
    if h.cw_curve:
        rw = q * h.wetted_area_m2 * _interp_array(h, froude_number(h, v))
    else:
        rw = _interp_array(h, v) * v * v - rf
    ra = 0.5 * h.air_rho * h.air_area_m2 * h.air_ca * v * v
    parts = ResistanceParts(sign * rf, sign * rw, sign * ra)
    if vs.ndim == 0:
        return ResistanceParts(*(float(x) for x in parts))
    return parts


def effective_power(h: HullParams, vs: Any) -> Any:
    """Pe = Rt(Vs) · Vs [W] (eq. 22); ≥ 0 whichever way the ship moves."""
    return resistance(h, vs) * vs
