"""replay play: every selected frame reaches the bus, in order, on the recorded schedule.

Timing runs on a fake clock (hil.replay.pacer's injectable clock and sleep), so the schedule is checked
exactly: the expected elapsed time is the trace's own span (python-can's LogReader) / speed."""

from __future__ import annotations

import itertools

import can
import pytest
from replay_helpers import frames

from hil.cli import main
from hil.replay.pacer import Pacer
from hil.replay.play import play
from hil.replay.select import Selection, parse_window, sender_ids
from enps_drivers.dbc import load_protocol

PROTOCOL = load_protocol()
HOST_CMD = PROTOCOL.frame("HOST_CMD").frame_id
MOVED = 1 + max(f.frame_id for f in PROTOCOL.frames)   # an ID no frame of the DBC has

_channels = itertools.count()


class FakeClock:
    def __init__(self):
        self.ns = 10**9

    def clock(self) -> int:
        return self.ns

    def sleep(self, s: float) -> None:
        self.ns += max(1, round(s * 1e9))


@pytest.fixture
def buses():
    channel = f"replay-play-{next(_channels)}"
    tx = can.Bus(interface="virtual", channel=channel)
    rx = can.Bus(interface="virtual", channel=channel)
    yield tx, rx
    tx.shutdown()
    rx.shutdown()


def received(rx) -> list[can.Message]:
    out = []
    msg = rx.recv(0)
    while msg is not None:
        out.append(msg)
        msg = rx.recv(0)
    return out


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_every_frame_in_order_on_the_recorded_schedule(recorded, buses, speed):
    tx, rx = buses
    clock = FakeClock()
    start = clock.ns
    res = play(recorded / "frames.blf", tx, pacer=Pacer(speed, clock_ns=clock.clock, sleep=clock.sleep))
    want = frames(recorded / "frames.blf")
    got = received(rx)
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == \
           [(m.arbitration_id, bytes(m.data)) for m in want]
    assert res.sent == len(want) and res.refused == 0
    span_ns = (want[-1].timestamp - want[0].timestamp) * 1e9 / speed
    assert clock.ns - start == pytest.approx(span_ns, abs=1e3)   # 1 µs: ns rounding per frame
    assert res.timing.error.max == 0                             # a fake clock wakes on time


def test_window_sender_remap_and_loops(recorded, buses):
    tx, rx = buses
    clock = FakeClock()
    host_ids = sender_ids(load_protocol(), "HOST")
    sel = Selection(window=parse_window("0.5:1.0"), only=host_ids, remap={HOST_CMD: MOVED})
    res = play(recorded / "frames.blf", tx, loops=2, selection=sel,
               pacer=Pacer(1.0, clock_ns=clock.clock, sleep=clock.sleep))
    all_frames = frames(recorded / "frames.blf")
    t0 = all_frames[0].timestamp
    want = [({HOST_CMD: MOVED}.get(m.arbitration_id, m.arbitration_id), bytes(m.data))
            for m in all_frames
            if 0.5 <= m.timestamp - t0 < 1.0 and m.arbitration_id in host_ids]
    got = [(m.arbitration_id, bytes(m.data)) for m in received(rx)]
    assert got == want + want
    assert res.loops == 2 and res.sent == 2 * len(want)


def test_refused_frames_are_counted_not_fatal(recorded, buses):
    tx, _ = buses
    clock = FakeClock()
    calls = itertools.count()

    def flaky_send(msg):
        if next(calls) % 10 == 0:
            raise can.CanOperationError("Transmit buffer full")
    res = play(recorded / "frames.blf", tx, send=flaky_send,
               pacer=Pacer(1.0, clock_ns=clock.clock, sleep=clock.sleep))
    n = len(frames(recorded / "frames.blf"))
    assert res.refused == (n + 9) // 10 and res.sent == n - res.refused


def test_cli_play_on_a_virtual_bus(recorded, capsys):
    assert main(["replay", "play", str(recorded / "frames.blf"), "--bus", "virtual:replay-cli",
                 "--speed", "20", "--window", "0:0.5"]) == 0
    out = capsys.readouterr().out
    assert "timing error" in out and "p99" in out


@pytest.mark.parametrize("argv, words", [
    (["--window", "5"], "START:END"),
    (["--remap", "0x80"], "OLD=NEW"),
    (["--sender", "NOBODY"], "no node"),
    (["--only", "NOT_A_FRAME"], "neither a frame ID"),
    (["--bus", "nonsense"], "INTERFACE:CHANNEL"),
])
def test_cli_play_bad_options_exit_2(recorded, capsys, argv, words):
    base = ["replay", "play", str(recorded / "frames.blf")]
    if "--bus" not in argv:
        base += ["--bus", "virtual:replay-bad"]
    assert main(base + argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1
