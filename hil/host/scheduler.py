"""Deterministic-rate tick scheduler: absolute deadlines, sleep then spin, no catch-up bursts.

Tick k is due at ``t0 + k·dt`` on a monotonic clock, computed in integer nanoseconds from the
rate as an exact fraction, so no error builds up over a long run. ``wait_next`` sleeps until
shortly before the deadline and, when the thread runs under SCHED_FIFO, spins the rest of the
way (docs/design/realtime.md: sleep wake-ups here are late by ~20-100 µs; spinning
without SCHED_FIFO makes things worse under contention, so it is not done then).

After an overrun the scheduler never runs a burst of ticks to catch up:

- if the next deadline has passed by less than one period, that tick runs at once (late);
- if it has passed by a period or more, every deadline already in the past is skipped and
  counted as missed, and the scheduler waits for the first deadline still in the future.

k always advances by the number of periods elapsed, so ``t = k·dt`` stays true for the model.
Only this module (and the replay pacer) reads the clock; clock and sleep are injectable.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable

from hil.host import rt
from hil.host.timing import Series, SeriesStats

__all__ = ["Scheduler", "SchedulerStats", "MIN_RATE_HZ", "MAX_RATE_HZ"]

MIN_RATE_HZ, MAX_RATE_HZ = 100, 5000
_NS = 1_000_000_000


def _fmt_us(ns: float) -> str:
    us = ns / 1e3
    return f"{us:.1f}" if us < 100 else f"{us:.0f}"


@dataclass(frozen=True)
class SchedulerStats:
    """End-of-run timing: lateness of each wake-up and compute time of each tick (ns)."""

    rate_hz: float
    period_ns: int
    ticks: int  # ticks run (returned by wait_next)
    last_k: int  # index of the last tick run; ticks + missed == last_k + 1
    missed: int  # deadlines skipped without running their tick
    stalls: int  # times one or more deadlines were skipped at once
    overruns: int  # times wait_next was entered after the next deadline had passed
    spinning: bool
    spin_ns: int
    lateness: SeriesStats
    compute: SeriesStats

    def lines(self) -> list[str]:
        lat, com = self.lateness, self.compute
        approx = "" if lat.exact and com.exact else " (histogram, <=0.8 % high)"
        spin = f"sleep+spin {self.spin_ns / 1e3:.0f} µs" if self.spinning else "sleep only"
        return [
            f"ticks {self.ticks} at {self.rate_hz:g} Hz ({spin}); "
            f"missed deadlines {self.missed} in {self.stalls} stalls, overruns {self.overruns}",
            f"wake-up lateness µs: p50 {_fmt_us(lat.p50)}  p99 {_fmt_us(lat.p99)}  "
            f"p99.9 {_fmt_us(lat.p999)}  max {_fmt_us(lat.max)}{approx}",
            f"tick compute µs: p50 {_fmt_us(com.p50)}  p99 {_fmt_us(com.p99)}  "
            f"max {_fmt_us(com.max)}  (budget {_fmt_us(self.period_ns)})",
        ]


class Scheduler:
    """Wake up at t0 + k·dt; see the module docstring for the overrun rule.

    :param rate_hz: tick rate, 100..5000 Hz (an exact fraction is used: 300 Hz has no drift).
    :param spin_ns: spin window before each deadline; capped at half a period so the thread
        always sleeps part of each tick (a thread that never sleeps is throttled by the kernel).
    :param spin: allow spinning. It happens only if the thread is SCHED_FIFO (see ``fifo``).
    :param fifo: whether the thread runs under SCHED_FIFO; None asks the kernel now.
    :param capacity: samples kept exactly per series before folding into a histogram.
    :param clock_ns: monotonic clock in integer ns. Never CLOCK_REALTIME (it jumps).
    :param sleep: sleep(seconds).

    Use::

        sched = Scheduler(1000, fifo=grants.fifo)
        while running:
            k, late_ns = sched.wait_next()
            step(k)
        sched.stop()
        print(*sched.stats().lines(), sep="\\n")
    """

    def __init__(self, rate_hz: float = 1000, *, spin_ns: int = 200_000, spin: bool = True,
                 fifo: bool | None = None, capacity: int = 1 << 20,
                 clock_ns: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], object] = time.sleep):
        if not MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ:
            raise ValueError(f"rate_hz must be {MIN_RATE_HZ}..{MAX_RATE_HZ}, got {rate_hz}")
        if spin_ns < 0:
            raise ValueError(f"spin_ns must be >= 0, got {spin_ns}")
        rate = Fraction(str(rate_hz)) if isinstance(rate_hz, float) else Fraction(rate_hz)
        self.rate_hz = float(rate)
        # deadline(k) = t0 + k * _NS * den // num: exact integer arithmetic, no drift.
        self._num, self._den = rate.numerator, rate.denominator
        self.period_ns = _NS * self._den // self._num
        self.spinning = bool(spin and spin_ns and (rt.running_fifo() if fifo is None else fifo))
        self.spin_ns = min(spin_ns, self.period_ns // 2) if self.spinning else 0
        self._clock, self._sleep = clock_ns, sleep
        self.lateness = Series(capacity)
        self.compute = Series(capacity)
        self.t0_ns: int | None = None
        self.k = -1  # index of the tick last returned
        self.ticks = 0
        self.missed = 0
        self.stalls = 0
        self.overruns = 0
        self.last_skipped = 0  # deadlines skipped just before the tick last returned
        self._woke_ns: int | None = None  # when the tick last returned started

    def deadline_ns(self, k: int) -> int:
        """Absolute deadline of tick k (needs ``start``)."""
        if self.t0_ns is None:
            raise RuntimeError("Scheduler.start() (or wait_next()) first")
        return self.t0_ns + k * _NS * self._den // self._num

    def start(self, t0_ns: int | None = None) -> int:
        """Fix t0 (default: one period from now) and return it. ``wait_next`` calls it lazily."""
        self.t0_ns = self._clock() + self.period_ns if t0_ns is None else t0_ns
        self.k, self._woke_ns = -1, None
        return self.t0_ns

    def wait_next(self) -> tuple[int, int]:
        """Wait for the next tick; return (k, lateness_ns), lateness = wake-up − deadline(k)."""
        if self.t0_ns is None:
            self.start()
        now = self._clock()
        if self._woke_ns is not None:
            self.compute.add(now - self._woke_ns)
        k = self.k + 1
        due = self.deadline_ns(k)
        skipped = 0
        if now > due:
            self.overruns += 1
            if now >= self.deadline_ns(k + 1):
                # Everything before now is lost: skip to the first deadline not yet past.
                k_next = (now - self.t0_ns) * self._num // (_NS * self._den)  # due <= now
                if self.deadline_ns(k_next) < now:
                    k_next += 1
                skipped = k_next - k
                k, due = k_next, self.deadline_ns(k_next)
        if now < due:
            now = self._wait_until(due, now)
        if skipped:
            self.missed += skipped
            self.stalls += 1
        self.last_skipped = skipped
        self.k = k
        self.ticks += 1
        self._woke_ns = now
        late = now - due
        self.lateness.add(late)
        return k, late

    def _wait_until(self, due: int, now: int) -> int:
        clock, sleep, spin = self._clock, self._sleep, self.spin_ns
        while True:
            remaining = due - now
            if remaining <= 0:
                return now
            if remaining > spin:
                sleep((remaining - spin) / 1e9)
            # else: inside the spin window (SCHED_FIFO only): poll the clock
            now = clock()

    def stop(self) -> None:
        """Record the compute time of the tick last returned. Safe to call twice."""
        if self._woke_ns is not None:
            self.compute.add(self._clock() - self._woke_ns)
            self._woke_ns = None

    def stats(self) -> SchedulerStats:
        return SchedulerStats(self.rate_hz, self.period_ns, self.ticks, self.k, self.missed,
                              self.stalls, self.overruns, self.spinning, self.spin_ns,
                              self.lateness.stats(), self.compute.stats())
