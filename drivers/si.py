"""From a DBC unit string to SI: the one place that knows what "rpm" or "mA" means.

A signal's value in SI is ``dbc_value * factor`` with the factor looked up by the signal's unit
string, so a scale factor of the wire format is never restated: the DBC gives rpm, this table
says what an rpm is.
"""

from __future__ import annotations

import math

from enps_drivers.errors import ProtocolError

_RAD_S_PER_RPM = 2.0 * math.pi / 60.0   # one revolution a minute

# unit string as written in a DBC → (SI unit, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "": ("", 1.0),
    "-": ("", 1.0),
    "tick": ("tick", 1.0),
    "rpm": ("rad/s", _RAD_S_PER_RPM),
    "1/min": ("rad/s", _RAD_S_PER_RPM),
    "rad/s": ("rad/s", 1.0),
    "N.m": ("N.m", 1.0),
    "Nm": ("N.m", 1.0),
    "N·m": ("N.m", 1.0),
    "mN.m": ("N.m", 1e-3),
    "mNm": ("N.m", 1e-3),
    "A": ("A", 1.0),
    "mA": ("A", 1e-3),
    "V": ("V", 1.0),
    "mV": ("V", 1e-3),
    "degC": ("degC", 1.0),  # temperatures stay in °C (an SI-accepted unit) for reading ease
    "°C": ("degC", 1.0),
    "W": ("W", 1.0),
    "kW": ("W", 1e3),
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
}


def si_factor(unit: str, where: str = "") -> float:
    """Factor that turns a value in ``unit`` into SI; ProtocolError for a unit we do not know."""
    try:
        return UNITS[unit.strip()][1]
    except KeyError:
        raise ProtocolError(None, f"{where}: unknown unit {unit!r} (known: "
                                  f"{', '.join(u for u in UNITS if u)})") from None


def si_unit(unit: str) -> str:
    return UNITS.get(unit.strip(), (unit, 1.0))[0]
