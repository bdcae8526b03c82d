"""The project's exceptions that the CAN side raises too, so ``drivers`` needs nothing of ``hil``.
Every user-facing failure is a :class:`HilError` and prints as one line (exit status 2);
:mod:`hil.errors` adds the runtime's own and is where the rest of the project imports them from.

Bad arguments to library functions raise ``ValueError``; these classes are for what a user, a
file or the bus got wrong, so the CLI can report them without a traceback.
"""

from __future__ import annotations


class HilError(Exception):
    """Base of every error the CLI reports as one line and exit status 2."""


class ConfigError(HilError, ValueError):
    """A profile, scenario or command-line value is wrong.

    Scenarios: a missing or unknown key, a wrong type, a negative mass, a P/D outside the
    propeller polynomial's range, a scenario time outside the cycle.
    """

    def __init__(self, path: object, key: str | None, reason: str):
        self.path, self.key, self.reason = str(path), key, reason
        where = f"{self.path}: {key}" if key else self.path
        super().__init__(f"{where}: {reason}")


class ProtocolError(HilError):
    """A frame or a CAN database breaks the bench protocol (names the frame ID).

    Scenarios: a DBC without a required frame, duplicate IDs, a trace from another DBC.
    """

    def __init__(self, frame_id: int | None, reason: str):
        self.frame_id, self.reason = frame_id, reason
        where = f"frame 0x{frame_id:03X}: " if frame_id is not None else ""
        super().__init__(f"{where}{reason}")


class BusError(HilError):
    """A CAN bus cannot be opened or used (wraps ``can.CanError`` with ``from``).

    Scenarios: unknown interface, channel down or absent, vendor library missing.
    """
