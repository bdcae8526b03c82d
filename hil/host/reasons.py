"""Why the host's supervisor left RUN (or never reached it), as a code: what a program acts on
(the ESTOP frame's Reason, a report's verdict). The text beside it in a Decision is for people
and may be reworded freely."""

from __future__ import annotations

from enum import IntEnum


class Reason(IntEnum):
    NONE = 0
    CYCLE_COMPLETE = 1
    OPERATOR_STOP = 2        # SIGINT/SIGTERM, once or twice
    START_TIMEOUT = 3        # the controllers were not seen healthy in time
    DRIVE_LOST = 4
    DRIVE_FAULT = 5          # the drive reports a fault
    LOAD_LOST = 6
    LOAD_FAULT = 7
    TL_EXCESS = 8            # the TL request stayed beyond the bench rating
    OVERSPEED = 9
    NON_FINITE = 10
    ENCODE_REFUSED = 11      # a value the bench protocol cannot carry
    RECORDING_FAILED = 12
    BUS_FAILED = 13
    ABORTED = 14             # an exception ended the run
    OPERATOR_ESTOP = 15      # the console's ESTOP (button, key): stopped at once, not a failure

    @property
    def failed(self) -> bool:
        """The run ended because something went wrong."""
        return self not in _NOT_FAILED


_NOT_FAILED = frozenset((Reason.NONE, Reason.CYCLE_COMPLETE, Reason.OPERATOR_STOP,
                         Reason.OPERATOR_ESTOP))
