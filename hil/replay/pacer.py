"""Replay pacing, kept apart from reading a trace (STYLE.md "Examples to follow", item 4).

A reader yields ``(timestamp_s, item)`` with no delays; ``Pacer.pace`` yields each item at the
absolute deadline ``t0 + (ts − ts0 − skipped) / speed`` on a monotonic clock. Every deadline is
computed from the first one, never from the previous wake-up, so sleep errors do not add up
(an hour of frames ends an hour after it started, give or take one wake-up).

- Gaps longer than ``skip_gap_s`` (trace time) are shortened to ``skip_gap_s``; the time cut
  out is added to ``skipped`` and the later deadlines shift by it.
- A timestamp earlier than one already seen does not move time back: the item goes out at once
  (at the latest deadline so far) and is counted in ``out_of_order``.
- Looping is the caller's: call ``pace`` again with a fresh iterator; statistics accumulate and
  each call starts its own t0.

The achieved timing error (wake-up − deadline) is recorded for the report.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, TypeVar

from hil.host.timing import Series, SeriesStats

__all__ = ["Pacer", "PacerStats"]

T = TypeVar("T")


@dataclass(frozen=True)
class PacerStats:
    """Replay timing: error of each release against its deadline (ns), gaps cut, disorder."""

    items: int
    out_of_order: int
    gaps_skipped: int
    skipped_s: float
    speed: float
    error: SeriesStats

    def lines(self) -> list[str]:
        e = self.error
        return [
            f"replayed {self.items} items at {self.speed:g}x; out of order {self.out_of_order}; "
            f"gaps cut {self.gaps_skipped} ({self.skipped_s:.3f} s)",
            f"timing error µs: p50 {e.p50 / 1e3:.1f}  p99 {e.p99 / 1e3:.1f}  "
            f"max {e.max / 1e3:.1f}" + ("" if e.exact else " (histogram)"),
        ]


class Pacer:
    """Release items at their recorded times, scaled by ``speed``.

    :param speed: playback speed factor (> 0; 2.0 plays twice as fast, ``math.inf`` no waits).
    :param skip_gap_s: longest gap (trace seconds) played as is; None plays every gap.
    :param spin_ns: spin this long before each deadline after sleeping (0: sleep only; spin
        only in a SCHED_FIFO thread, see hil.host.scheduler).
    :param capacity: timing-error samples kept exactly before folding into a histogram.
    :param clock_ns: monotonic clock, integer ns.
    :param sleep: sleep(seconds).
    :raises ValueError: speed not > 0, negative skip_gap_s or spin_ns.
    """

    def __init__(self, speed: float = 1.0, *, skip_gap_s: float | None = None, spin_ns: int = 0,
                 capacity: int = 1 << 20, clock_ns: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], object] = time.sleep):
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        if skip_gap_s is not None and not skip_gap_s >= 0:
            raise ValueError(f"skip_gap_s must be >= 0, got {skip_gap_s}")
        if spin_ns < 0:
            raise ValueError(f"spin_ns must be >= 0, got {spin_ns}")
        self.speed = float(speed)
        self.skip_gap_s = skip_gap_s
        self.spin_ns = spin_ns
        self._clock, self._sleep = clock_ns, sleep
        self.error = Series(capacity)
        self.items = 0
        self.out_of_order = 0
        self.gaps_skipped = 0
        self.skipped_s = 0.0

    def pace(self, timed_items: Iterable[tuple[float, T]], t0_ns: int | None = None
             ) -> Iterator[T]:
        """Yield each item of ``(timestamp_s, item)`` pairs at its deadline.

        t0 (the first item's deadline) defaults to the moment the first item is pulled.
        """
        clock, sleep, spin, error = self._clock, self._sleep, self.spin_ns, self.error
        ns_per_s = 0.0 if math.isinf(self.speed) else 1e9 / self.speed
        skip_gap = self.skip_gap_s
        ts0 = last_ts = None
        cut = 0.0  # trace seconds removed by gap skipping, in this pass
        for ts, item in timed_items:
            if ts0 is None:
                ts0 = last_ts = ts
                if t0_ns is None:
                    t0_ns = clock()
            elif ts < last_ts:
                self.out_of_order += 1
                ts = last_ts  # never back in time
            else:
                gap = ts - last_ts
                if skip_gap is not None and gap > skip_gap:
                    cut += gap - skip_gap
                    self.gaps_skipped += 1
                    self.skipped_s += gap - skip_gap
                last_ts = ts
            # Absolute: from the first timestamp, not from the previous item.
            due = t0_ns + round((ts - ts0 - cut) * ns_per_s)
            now = clock()
            while now < due:
                remaining = due - now
                if remaining > spin:
                    sleep((remaining - spin) / 1e9)
                now = clock()
            error.add(now - due)
            self.items += 1
            yield item

    def stats(self) -> PacerStats:
        return PacerStats(self.items, self.out_of_order, self.gaps_skipped, self.skipped_s,
                          self.speed, self.error.stats())
