"""``replay play``: put a trace on a bus with its original timing.

Frames are read one at a time, selected and remapped (:mod:`hil.replay.select`) and released by
:class:`hil.replay.pacer.Pacer` on an absolute schedule (t0 + (ts − ts0)/speed), so late wake-ups do not
accumulate. A frame the bus refuses (a full TX queue, an FD frame on a classic bus) is counted,
not fatal; error frames are never sent. The report gives the achieved timing error. Reading
stops at a frame whose timestamp is not a time (:mod:`hil.replay.source`), so none reaches the
pacer; a trace that is not whole is played once and the report says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import can

from hil.errors import BusError
from hil.replay.pacer import Pacer, PacerStats
from hil.replay.select import Selection
from hil.replay.source import TraceCounts, open_trace, with_progress

_MAX_ERRORS_IN_A_ROW = 1000    # a bus that refuses this many frames in a row is gone


@dataclass
class PlayResult:
    sent: int = 0
    refused: int = 0
    refused_why: str = ""
    loops: int = 0
    skipped: int = 0
    timing: PacerStats | None = None
    counts: list[TraceCounts] = field(default_factory=list)

    def lines(self) -> list[str]:
        out = [f"sent {self.sent:,} frames in {self.loops} pass(es); {self.skipped:,} not selected"]
        if self.refused:
            out.append(f"{self.refused:,} frames refused by the bus (last: {self.refused_why})")
        if self.timing is not None:
            out += self.timing.lines()
        if self.counts:
            out += [f"trace: {x}" for x in self.counts[0].lines()]
        return out


def play(trace: str | Path, bus: can.BusABC, speed: float = 1.0, loops: int = 1,
         selection: Selection | None = None, pacer: Pacer | None = None,
         progress: Callable[[int, int], None] | None = None,
         send: Callable[[can.Message], None] | None = None) -> PlayResult:
    """Send ``trace``'s selected frames on ``bus`` ``loops`` times at ``speed``.

    :param pacer: a ready Pacer (tests give one with a fake clock); default Pacer(speed)
    :param send: replaces ``bus.send`` (tests)
    :raises TraceError: not a readable trace
    :raises BusError: the bus refused every frame for a long stretch
    """
    if loops < 1:
        raise ValueError("loops must be at least 1")
    pacer = pacer or Pacer(speed)
    send = send or bus.send
    res = PlayResult()
    in_a_row = 0
    for _ in range(loops):
        sel = Selection(**{**(selection.__dict__ if selection else {}),
                           "selected": 0, "skipped": 0, "skip_odd": True})
        src = open_trace(trace)
        frames = with_progress(src, progress) if progress is not None else iter(src)
        try:
            for msg in pacer.pace(sel.apply(frames)):
                try:
                    send(msg)
                except (can.CanError, OSError, ValueError) as exc:
                    res.refused += 1
                    res.refused_why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                    in_a_row += 1
                    if in_a_row >= _MAX_ERRORS_IN_A_ROW:
                        raise BusError(f"the bus refused {in_a_row} frames in a row: "
                                       f"{res.refused_why}") from None
                    continue
                in_a_row = 0
                res.sent += 1
        finally:
            src.close()
        res.loops += 1
        res.skipped += sel.skipped
        res.counts.append(src.counts)
        if src.counts.incomplete:      # a trace that is not whole is not played again
            break
    res.timing = pacer.stats()
    return res
