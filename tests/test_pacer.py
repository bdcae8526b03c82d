"""Replay pacer on a fake clock. Expected release times are worked out by hand from the
definition deadline = t0 + (ts − ts0 − cut gaps) / speed."""

from __future__ import annotations

import math
from itertools import repeat

import numpy as np
import pytest

from hil.replay.pacer import Pacer

S = 1_000_000_000


class FakeClock:
    def __init__(self, start_ns: int = 5 * 10**12, read_cost_ns: int = 0, oversleep=None):
        self.now = start_ns
        self.read_cost_ns = read_cost_ns
        self.oversleep = oversleep
        self.sleeps = 0

    def clock_ns(self) -> int:
        self.now += self.read_cost_ns
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps += 1
        self.now += round(seconds * 1e9) + (self.oversleep() if self.oversleep else 0)


def releases(pacer: Pacer, clock: FakeClock, stamps, t0_ns=None):
    """Clock reading at each release, relative to t0."""
    t0 = clock.now if t0_ns is None else t0_ns
    return [clock.now - t0 for _ in pacer.pace(zip(stamps, range(len(stamps))), t0_ns)]


def pacer_on(clock: FakeClock, **kw) -> Pacer:
    return Pacer(clock_ns=clock.clock_ns, sleep=clock.sleep, **kw)


def test_deadlines_exact():
    clock = FakeClock()
    pacer = pacer_on(clock)
    stamps = [100.0, 100.1, 100.25, 101.0, 101.0]
    got = releases(pacer, clock, stamps)
    assert got == [0, 100_000_000, 250_000_000, S, S]
    assert pacer.stats().error.max == 0 and pacer.stats().items == 5


@pytest.mark.parametrize("speed, expected", [
    (2.0, [0, 50_000_000, 500_000_000]),
    (0.5, [0, 200_000_000, 2 * S]),
])
def test_speed_factor(speed, expected):
    clock = FakeClock()
    assert releases(pacer_on(clock, speed=speed), clock, [0.0, 0.1, 1.0]) == expected


def test_infinite_speed_never_sleeps():
    clock = FakeClock()
    assert releases(pacer_on(clock, speed=math.inf), clock, [0.0, 5.0, 60.0]) == [0, 0, 0]
    assert clock.sleeps == 0


def test_gap_skipping():
    clock = FakeClock()
    pacer = pacer_on(clock, skip_gap_s=2.0)
    # Gaps 1, 10, 1, 0.5, 3 s: the 10 s gap plays as 2 s (8 s cut), the 3 s gap as 2 s (1 s cut).
    got = releases(pacer, clock, [0.0, 1.0, 11.0, 12.0, 12.5, 15.5])
    assert got == [0, S, 3 * S, 4 * S, 4_500_000_000, 6_500_000_000]
    st = pacer.stats()
    assert st.gaps_skipped == 2 and st.skipped_s == pytest.approx(9.0)


def test_out_of_order_does_not_go_back_in_time():
    clock = FakeClock()
    pacer = pacer_on(clock)
    got = releases(pacer, clock, [0.0, 1.0, 0.5, 0.2, 2.0])
    # 0.5 and 0.2 come after 1.0: released at once, at the 1 s mark; 2.0 keeps its deadline.
    assert got == [0, S, S, S, 2 * S]
    assert pacer.stats().out_of_order == 2


def test_timing_error_recorded_and_loops_accumulate():
    over = iter([30_000, 70_000, 10_000] * 2)
    clock = FakeClock(oversleep=lambda: next(over))
    pacer = pacer_on(clock)
    for _ in range(2):  # looping is the caller's: a fresh pass, its own t0
        got = releases(pacer, clock, [0.0, 0.01, 0.02, 0.03])
        # Each sleep overshoots; the next deadline is still t0 + ts (absolute).
        assert got == [0, 10_030_000, 20_070_000, 30_010_000]
    st = pacer.stats()
    assert st.items == 8 and st.error.max == 70_000
    errors = [0, 30_000, 70_000, 10_000] * 2
    assert st.error.p50 == np.percentile(errors, 50, method="inverted_cdf")
    assert len(st.lines()) == 2


def test_spin_before_deadline():
    clock = FakeClock(read_cost_ns=1_000)
    pacer = pacer_on(clock, spin_ns=200_000)
    got = releases(pacer, clock, [0.0, 0.001, 0.002], t0_ns=clock.now)
    # Sleep ends 200 µs early, then the clock is polled every 1 µs up to the deadline.
    assert all(0 <= g - i * 1_000_000 < 2_000 for i, g in enumerate(got))
    assert clock.sleeps == 2


def test_no_drift_after_an_hour_of_frames():
    n = 3_600_000  # one hour at 1 kHz
    rng = np.random.default_rng(5)
    over = rng.integers(0, 500_000, size=n).tolist()  # each sleep overshoots 0..0.5 ms
    draw = iter(over)
    clock = FakeClock(oversleep=draw.__next__)
    pacer = pacer_on(clock)
    epoch = 1.7e9  # trace timestamps are seconds since 1970: 0.24 µs float resolution here
    stamps = (epoch + np.arange(n) / 1000.0).tolist()
    t0 = clock.now
    for _ in pacer.pace(zip(stamps, repeat(None)), t0):
        pass
    # The last frame is released at t0 + 3599.999 s plus only its own oversleep (the first
    # frame's deadline is t0 itself, so it does not sleep: n − 1 sleeps in all).
    final = clock.now - (t0 + 3_599_999 * 1_000_000)
    assert abs(final - over[n - 2]) <= 1_000
    st = pacer.stats()
    assert st.items == n and st.out_of_order == 0
    # Frame i is late by exactly the oversleep of its own sleep (the max is kept exact even
    # after the samples were folded into the histogram).
    assert not st.error.exact and st.error.max == max(over[: n - 1])


@pytest.mark.parametrize("kw", [{"speed": 0}, {"speed": -1}, {"skip_gap_s": -1.0},
                                {"spin_ns": -5}])
def test_bad_arguments(kw):
    with pytest.raises(ValueError):
        Pacer(**kw)
