"""The full-scale ship plant as the host and the reference simulation step it: propeller ↔ hull
↔ ship motion (eq. 7-8 of :mod:`hil.ship.motion`) at a given shaft speed. Floats in, floats out."""

from __future__ import annotations

import math
from pathlib import Path

from hil.ship.hull import resistance
from hil.ship.motion import advance_speed, surge_acceleration
from hil.ship.profile import ShipProfile, load_ship
from hil.ship.propeller import propeller_loads

_TWO_PI = 2.0 * math.pi

class ShipPlant:
    """Propeller, hull and ship of one profile with the constants of the per-tick path
    hoisted out. State (the ship speed) belongs to the caller."""

    def __init__(self, profile: ShipProfile):
        self.profile = profile
        self.propulsion = profile.propulsion
        self._prop, self._hull, self._ship = profile.propeller, profile.hull, profile.ship
        self._diameter = profile.propeller.D
        # J is reported only while the shaft turns at more than 5 % of its rated speed: near
        # standstill with way on it grows without bound and says nothing useful
        self._j_min_n = 0.05 * profile.propulsion.rated_speed_rad_s / _TWO_PI

    @property
    def rated_torque(self) -> float:
        return self.propulsion.rated_torque_Nm

    @property
    def max_speed(self) -> float:
        return self.propulsion.rated_speed_rad_s

    def forces(self, omega: float, vs: float) -> tuple[float, float, float, float]:
        """(Tp, Qp, Rt, J) at shaft speed ω (rad/s) and ship speed Vs (m/s)."""
        va = advance_speed(self._ship, vs)
        tp, qp = propeller_loads(self._prop, omega, va)
        rt = resistance(self._hull, vs)
        n = omega / _TWO_PI
        j = va / (n * self._diameter) if abs(n) > self._j_min_n else 0.0
        return tp, qp, rt, j

    def ship_speed_step(self, vs: float, tp: float, rt: float, dt: float) -> float:
        """Eq. 8 with thrust deduction, explicit Euler over dt (the ship's time constant is tens
        of seconds, the step at most 0.1 s)."""
        return vs + dt * surge_acceleration(self._ship, tp, rt)

def load_plant(ship: str | Path | None = None) -> ShipPlant:
    """The plant of a ship profile given by name or path (default: profiles/ship.yaml)."""
    from hil.profiles import resolve

    path = resolve(ship, "") if ship not in (None, "") else None
    return ShipPlant(load_ship(path))
