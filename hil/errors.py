"""The project's exceptions. Every user-facing failure is one of these and prints as one line.

The CAN side's (:class:`HilError` and the configuration, protocol and bus errors) live in
:mod:`enps_drivers.errors`, which needs nothing of ``hil``; this module adds the runtime's own.
"""

from __future__ import annotations

from enps_drivers.errors import BusError, ConfigError, HilError, ProtocolError

__all__ = ["HilError", "ConfigError", "ProtocolError", "BusError", "TraceError", "SafetyTrip"]


class TraceError(HilError):
    """A trace file cannot be read: not a trace, unknown extension, unreadable."""


class SafetyTrip(HilError):
    """The safety supervisor stopped a run (lost controller, over-speed, non-finite value...)."""
