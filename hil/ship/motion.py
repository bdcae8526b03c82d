"""Ship surge motion and the propulsion powers (paper eq. 7, 8, 22-24), as pure step helpers.

    m dVs/dt = Tp (1 − t) − Rt(Vs)        eq. 8 with the thrust deduction t
    Va = (1 − w) Vs                        eq. 7
    Pe = Rt Vs,  Pa = ω Qp,  ηg = Pe / Pa  eq. 22-24

The paper writes eq. 8 with t = 0; t is kept so the powers of its Figs. 15-16 can be met (see
docs/calibration.md). The mass is the paper's 351 t without surge
added mass. The time loop belongs to the simulation; :func:`steady_state` gives the
equilibrium at a constant shaft speed (initial conditions, calibration, Fig. 14 checks).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from hil.config import param
from hil.ship.hull import resistance
from hil.ship.propeller import propeller_loads

if TYPE_CHECKING:
    from hil.ship.profile import ShipProfile

__all__ = ["ShipParams", "SteadyState", "advance_speed", "surge_acceleration", "ship_acceleration",
           "absorbed_power", "quasi_propulsive_coefficient", "steady_state"]


@dataclass(frozen=True)
class ShipParams:
    """Rigid-body and hull-propeller interaction data of the vessel."""

    mass_kg: float = param(unit="kg", ge=1.0, le=1e9,
                           doc="ship mass m (Table I: 351 t); 1 kg-1 Mt: a tank model to beyond "
                               "the largest ship")
    length_m: float = param(unit="m", ge=1.0, le=500.0,
                            doc="ship length (Table I), for the record; as the hull's")
    breadth_m: float = param(unit="m", ge=0.1, le=100.0,
                             doc="ship breadth (Table I), for the record; the widest ships are ~70 m")
    t: float = param(ge=0, lt=1, doc="thrust deduction fraction; at 1 the screw would push nothing")
    w: float = param(ge=0, lt=1, doc="Taylor wake fraction (eq. 7); at 1 no water reaches the screw")


class SteadyState(NamedTuple):
    omega: float  # shaft speed [rad/s]
    vs: float     # ship speed [m/s]
    va: float     # advance speed [m/s]
    tp: float     # thrust [N]
    qp: float     # propeller torque [N·m]
    rt: float     # resistance [N]
    pe: float     # effective power [W]
    pa: float     # absorbed power [W]
    eta_g: float  # quasi-propulsive coefficient Pe/Pa


def advance_speed(s: ShipParams, vs: Any) -> Any:
    """Va = (1 − w) Vs (eq. 7)."""
    return (1.0 - s.w) * vs


def surge_acceleration(s: ShipParams, tp: Any, rt: Any) -> Any:
    """dVs/dt [m/s²] from eq. 8 with thrust deduction, the resistance given: (Tp (1 − t) − Rt) / m."""
    return (tp * (1.0 - s.t) - rt) / s.mass_kg


def ship_acceleration(params: ShipProfile, vs: Any, tp: Any) -> Any:
    """dVs/dt [m/s²] from eq. 8 at ship speed Vs: :func:`surge_acceleration` with Rt(Vs)."""
    return surge_acceleration(params.ship, tp, resistance(params.hull, vs))


def absorbed_power(omega_rad_s: Any, qp_nm: Any) -> Any:
    """Pa = 2π n Qp = ω Qp [W] (eq. 23)."""
    return omega_rad_s * qp_nm


def quasi_propulsive_coefficient(pe_w: float, pa_w: float, pa_min_w: float = 1.0) -> float:
    """ηg = Pe / Pa (eq. 24); 0 when |Pa| < ``pa_min_w`` (shaft stopped, ratio undefined)."""
    return pe_w / pa_w if abs(pa_w) >= pa_min_w else 0.0


def steady_state(params: ShipProfile, omega_rad_s: float) -> SteadyState:
    """The equilibrium Tp((1 − w) Vs)(1 − t) = Rt(Vs) at a constant shaft speed (brentq)."""
    from scipy.optimize import brentq  # only here: keeps the per-tick imports light
    omega = float(omega_rad_s)
    if omega == 0.0:
        return SteadyState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    sign = 1.0 if omega > 0 else -1.0

    def surplus(v: float) -> float:  # net force for ship speed sign·v
        vs = sign * v
        tp, _ = propeller_loads(params.propeller, omega, advance_speed(params.ship, vs))
        return sign * ship_acceleration(params, vs, tp)

    hi = 1.0
    while surplus(hi) > 0.0:  # thrust falls and resistance rises with speed: a bracket exists
        hi *= 2.0
        if hi > 1e3:
            raise ValueError("no steady ship speed below 1000 m/s")
    v = sign * brentq(surplus, 0.0, hi, xtol=1e-13, rtol=4 * np.finfo(float).eps, maxiter=200)
    va = advance_speed(params.ship, v)
    tp, qp = propeller_loads(params.propeller, omega, va)
    rt = resistance(params.hull, v)
    pe, pa = rt * v, absorbed_power(omega, qp)
    return SteadyState(omega, v, va, tp, qp, rt, pe, pa, quasi_propulsive_coefficient(pe, pa))
