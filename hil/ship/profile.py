"""The ship profile (profiles/ship.yaml): propeller, hull, ship and full-scale propulsion data."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from hil.config import build, load_yaml, param
from hil.profiles import resolve
from hil.ship.hull import HullParams
from hil.ship.motion import ShipParams
from hil.ship.propeller import PropellerParams
from hil.units import rpm_to_rad_s

__all__ = ["PropulsionParams", "ShipProfile", "load_ship", "default_ship_path"]


@dataclass(frozen=True)
class PropulsionParams:
    """Full-scale propulsion motor and shaft of the reference system (§IV, Fig. 9)."""

    rated_power_W: float = param(unit="W", ge=100.0, le=1e8,
                                 doc="rated power of the propulsion motor; up to 100 MW (the "
                                     "largest are ~80 MW)")
    rated_speed_rpm: float = param(unit="rpm", ge=10.0, le=5000.0,
                                   doc="rated (base) speed; propeller shafts turn 50-2000 rpm")
    Jt: float = param(unit="kg*m^2", ge=1e-3, le=1e7,
                      doc="total rotating inertia: motor + shaft + propeller + entrained water; "
                          "10⁻³-10⁷ kg·m²: a model screw to the largest shaft lines")
    f: float = param(unit="N*m*s/rad", ge=0, le=1e6,
                     doc="viscous friction coefficient (eq. 16); below what takes the rated torque at "
                         "rated speed (checked)")
    torque_max_Nm: float = param(unit="N*m", ge=0.1, le=1e8,
                                 doc="torque limit of the drive; at least the rated torque (checked)")
    torque_time_constant_s: float = param(unit="s", ge=1e-4, le=10.0,
                                          doc="first-order torque loop; 0.1 ms-10 s: current "
                                              "loops of any drive")

    def __post_init__(self) -> None:
        if self.f * self.rated_speed_rad_s >= self.rated_torque_Nm:
            raise ValueError(f"f {self.f:g} N*m*s/rad takes {self.f * self.rated_speed_rad_s:.0f} N*m at "
                             f"rated speed, all the rated torque {self.rated_torque_Nm:.0f} N*m")
        if self.torque_max_Nm < self.rated_torque_Nm:
            raise ValueError(f"torque_max_Nm {self.torque_max_Nm:g} is below the rated torque "
                             f"{self.rated_torque_Nm:.0f} N*m (rated_power_W / rated speed)")

    @property
    def rated_speed_rad_s(self) -> float:
        return rpm_to_rad_s(self.rated_speed_rpm)

    @property
    def rated_torque_Nm(self) -> float:
        return self.rated_power_W / (self.rated_speed_rpm * 2.0 * math.pi / 60.0)


@dataclass(frozen=True)
class ShipProfile:
    propeller: PropellerParams
    hull: HullParams
    ship: ShipParams
    propulsion: PropulsionParams
    description: str = param("", doc="one line for reports")

    def __post_init__(self) -> None:
        if not math.isclose(self.propeller.rho, self.hull.rho, rel_tol=1e-9):
            raise ValueError(f"propeller.rho {self.propeller.rho:g} and hull.rho "
                             f"{self.hull.rho:g} must be the same water")


def default_ship_path() -> Path:
    return resolve("ship", "")


def load_ship(name_or_path: str | Path | None = None) -> ShipProfile:
    """Load a ship profile by path or by name under profiles/ (default: profiles/ship.yaml).

    Raises ConfigError (one line naming file and key) for any mistake in the file.
    """
    path = resolve(name_or_path or "ship", "")
    return build(ShipProfile, load_yaml(path), path)
