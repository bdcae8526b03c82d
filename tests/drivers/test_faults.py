"""Comm faults end to end: BenchNode frames → FeedbackFaults → the host's HostDrivers.receive.

The expected classes are worked out by hand from the reception rules of drivers/README.md
("Reception rules", first failure wins; a frame with a good CRC sets the counter reference, one
with a bad CRC or wrong DLC does not) and the E2E counter rule (the sender starts at 0 and adds 1
per frame; DRIVE_FB and LOAD_FB go out once per tick, DRIVE_FB2 every 10 ticks). Every delivered
frame is also checked against the host: a frame it does not file as GOOD leaves every feedback
value as it was, and a GOOD frame carries the genuine answer of the tick it echoes.
"""

from dataclasses import fields
from math import pi

import can
import pytest
from hypothesis import given, settings, strategies as st

from enps_drivers.bench_node import BenchNode
from enps_drivers.dbc import load_protocol
from enps_drivers.faults import FeedbackFaults
from enps_drivers.host import HostDrivers, Link
from enps_drivers.receiver import Verdict
from helpers import e2e_p01_crc

PROTOCOL = load_protocol()
V = {"G": Verdict.GOOD, "S": Verdict.SKIPPED_COUNTER, "R": Verdict.REPEATED_COUNTER,
     "B": Verdict.BAD_CRC, "W": Verdict.WRONG_DLC, "O": Verdict.OUT_OF_RANGE}
FEEDBACK = ("DRIVE_FB", "DRIVE_FB2", "LOAD_FB")  # DBC: BO_ lines with sender DRIVE or LOAD


def speed(tick):   # rad/s; every answer carries values of its own tick
    return 0.5 * tick


def answer(bench, tick):
    return bench.answer(
        tick,
        drive=dict(speed=speed(tick), torque=0.01 * tick, state="RUNNING", open_phase_mask=0,
                   ftc_active=False),
        load=dict(i_a=0.1 * tick, v_a=0.2 * tick, torque=0.01 * tick, state="RUNNING"),
        drive_slow=dict(iq_main=0.05 * tick, iq_sec=0.0, v_dc=100.0, winding_temp=40.0))


def values(fb):
    """The feedback values the host would act on (not the ages and link states)."""
    skip = {"link", "age", "ages", "answered_tick"}
    return tuple(getattr(part, f.name) for part in (fb.drive, fb.load)
                 for f in fields(part) if f.name not in skip)


def check_host_used(host, msg, verdict, before, tick):
    fb = host.feedback(tick)
    if verdict is not Verdict.GOOD:
        assert values(fb) == before, f"tick {tick}: a {verdict} frame changed the feedback"
        return
    name = PROTOCOL.by_id(msg.arbitration_id).name
    if name == "DRIVE_FB":
        echo = fb.drive.tick_echo
        assert fb.drive.speed == pytest.approx(speed(echo), abs=0.011)  # 0.1 rpm resolution
        assert fb.drive.state == "RUNNING"
    elif name == "LOAD_FB":
        echo = fb.load.tick_echo
        assert fb.load.i_a == pytest.approx(0.1 * echo, abs=0.006)
        assert fb.load.state == "RUNNING"
    else:
        assert fb.drive.winding_temp == 40.0 and fb.drive.v_dc == pytest.approx(100.0)


def run(faults, ticks, events=None, bench=None, host=None):
    """Tick the emulator's send path into the host. ``events``: tick -> f(faults, tick), called
    before that tick's answer. Returns (tick, frame, verdict, lost, frame sent) per frame."""
    bench = bench or BenchNode()
    host = host or HostDrivers()
    seen = []
    for k in ticks:
        if events and k in events:
            events[k](faults, k)
        for msg in faults.process(answer(bench, k), k):
            before = values(host.feedback(k))
            verdict = host.receive(msg, k)
            check_host_used(host, msg, verdict, before, k)
            seen.append((k, host.last_reception.frame, verdict, host.last_reception.lost, msg))
    return seen


def pattern(seen, frame, ticks):
    """One letter per tick for ``frame``: its verdict, '.' when nothing was delivered."""
    by_tick = {k: v for k, f, v, _, _ in seen if f == frame}
    letter = {v: c for c, v in V.items()}
    return "".join(letter[by_tick[k]] if k in by_tick else "." for k in ticks)


def arm(*args):
    return lambda faults, tick: faults.arm(*args, tick)


# Armed at tick 3 on DRIVE for 6 ticks (ticks 3..8), every 2nd frame: DRIVE_FB of ticks 4, 6, 8.
# A frame the host could not check or never got leaves the reference at the previous counter, so
# the next one is one ahead of due (S, 1 lost); REPEAT/SKIP/STALE move the sender's counter, so
# the frame after them is in sequence; OUT_OF_RANGE has a good CRC and counter, so the next is G.
EVERY_2ND = [
    ("DROP", "GGGG.S.S.SGG", 1),
    ("CORRUPT_CRC", "GGGGBSBSBSGG", 1),
    ("SILENT", "GGG......SGG", 6),       # N is ignored; ticks 3..8 are 6 lost frames
    ("REPEAT_COUNTER", "GGGGRGRGRGGG", None),
    ("SKIP_COUNTER", "GGGGSGSGSGGG", 1),
    ("WRONG_DLC", "GGGGWSWSWSGG", 1),
    ("OUT_OF_RANGE", "GGGGOGOGOGGG", None),
    ("STALE", "GGGGRGRGRGGG", None),
]


@pytest.mark.parametrize("kind,expected,lost", EVERY_2ND)
def test_every_2nd_frame(kind, expected, lost):
    faults = FeedbackFaults()
    ticks = range(12)
    seen = run(faults, ticks, {3: arm(kind, "DRIVE", 2, 6)})
    assert pattern(seen, "DRIVE_FB", ticks) == expected
    assert pattern(seen, "LOAD_FB", ticks) == "G" * 12           # not the target
    assert pattern(seen, "DRIVE_FB2", ticks) == "G.........G."   # outside the fault
    assert {gap for _, f, v, gap, _ in seen if v is Verdict.SKIPPED_COUNTER} <= {lost}
    assert faults.injected == {kind: 6 if kind == "SILENT" else 3}
    assert faults.active is None  # over at tick 9


# Every frame (N 0 or 1) for 3 ticks from tick 3.
EVERY_FRAME = [
    ("DROP", "GGG...SG", 3), ("CORRUPT_CRC", "GGGBBBSG", 3), ("SILENT", "GGG...SG", 3),
    ("REPEAT_COUNTER", "GGGRRRGG", None), ("SKIP_COUNTER", "GGGSSSGG", 1),
    ("WRONG_DLC", "GGGWWWSG", 3), ("OUT_OF_RANGE", "GGGOOOGG", None), ("STALE", "GGGRRRGG", None),
]


@pytest.mark.parametrize("n", [0, 1])
@pytest.mark.parametrize("kind,expected,lost", EVERY_FRAME)
def test_every_frame(kind, expected, lost, n):
    ticks = range(8)
    seen = run(FeedbackFaults(), ticks, {3: arm(kind.lower(), "drive", n, 3)})  # scenario spelling
    assert pattern(seen, "DRIVE_FB", ticks) == expected
    assert {gap for _, f, v, gap, _ in seen if v is Verdict.SKIPPED_COUNTER} <= {lost}


def drive_fb(seen):
    return [(k, msg) for k, f, _, _, msg in seen if f == "DRIVE_FB"]


def decode(msg):
    return PROTOCOL.frame("DRIVE_FB").message.decode(bytes(msg.data), decode_choices=False)


def test_wire_contents_of_the_counter_kinds():
    ticks = range(6)
    for kind in ("REPEAT_COUNTER", "STALE", "SKIP_COUNTER"):
        frames = dict(drive_fb(run(FeedbackFaults(), ticks, {4: arm(kind, "DRIVE", 1, 1)})))
        before, hit = decode(frames[3]), decode(frames[4])
        if kind == "STALE":  # the previous payload unchanged
            assert bytes(frames[4].data) == bytes(frames[3].data)
        elif kind == "REPEAT_COUNTER":  # fresh values, the previous counter
            assert hit["Counter"] == before["Counter"] == 3
            assert hit["ShaftSpeed"] == pytest.approx(speed(4) * 30 / pi, abs=0.06)
        else:  # tick 4's counter is 4; one extra step makes it 5
            assert hit["Counter"] == 5
        assert decode(frames[5])["Counter"] == (hit["Counter"] + 1) % 15


def test_out_of_range_spoils_one_signal_beyond_its_dbc_max():
    ticks = range(5)
    frames = dict(drive_fb(run(FeedbackFaults(), ticks, {4: arm("OUT_OF_RANGE", "DRIVE", 1, 1)})))
    spec = PROTOCOL.frame("DRIVE_FB")
    spoiled = spec.message.decode(bytes(frames[4].data), decode_choices=False)
    genuine = spec.message.decode(BenchNode().drive_fb(4, speed(4), 0.04, "RUNNING", 0, False).data,
                                  decode_choices=False)
    beyond = [s.name for s in spec.signals if s.maximum is not None and spoiled[s.name] > s.maximum]
    changed = [name for name in spoiled if spoiled[name] != genuine[name]]
    assert len(beyond) == 1 and set(changed) <= {beyond[0], "CRC", "Counter"}
    assert spoiled["Counter"] == 4
    assert frames[4].data[0] == e2e_p01_crc(spec.data_id, bytes(frames[4].data))


def test_delay_holds_in_order_and_releases_at_the_end():
    # held 2 ticks from tick 3 for 6 ticks: tick t's frame goes out at t + 2 while the fault
    # lasts (ticks 3..8); at tick 9 the frames of ticks 7 and 8 come out, then tick 9's own
    ticks = range(12)
    seen = run(FeedbackFaults(), ticks, {3: arm("DELAY", "DRIVE", 2, 6)})
    got = [(k, int(decode(msg)["TickEcho"])) for k, msg in drive_fb(seen)]
    assert got == [(0, 0), (1, 1), (2, 2), (5, 3), (6, 4), (7, 5), (8, 6), (9, 7), (9, 8),
                   (9, 9), (10, 10), (11, 11)]
    assert pattern(seen, "DRIVE_FB", ticks) == "GGG..GGGGGGG"  # in order: every counter is due


def test_delay_cleared_by_bench_ctrl_releases_what_it_holds():
    ticks = range(8)
    events = {3: arm("DELAY", "DRIVE", 5, 0), 5: arm("NONE", "NONE", 0, 0)}
    seen = run(FeedbackFaults(), ticks, events)
    got = [(k, int(decode(msg)["TickEcho"])) for k, msg in drive_fb(seen)]
    assert got == [(0, 0), (1, 1), (2, 2), (5, 3), (5, 4), (5, 5), (6, 6), (7, 7)]
    assert all(v is Verdict.GOOD for _, f, v, _, _ in seen)


def test_delay_longer_than_the_timeout_loses_the_drive_until_frames_flow_again():
    # docs/design/reception.md: lost when the last good main frame is older than 3 ticks. Held 5
    # ticks from tick 2: nothing arrives on ticks 2..6, so at tick 5 the tick-1 frame is 4 old;
    # from tick 7 the frames flow again, 5 ticks late, which only answered_tick shows
    bench, host, faults = BenchNode(), HostDrivers(), FeedbackFaults()
    run(faults, range(5), {2: arm("DELAY", "DRIVE", 5, 0)}, bench, host)
    assert host.feedback(4).drive.link is Link.OK
    run(faults, range(5, 6), None, bench, host)
    assert host.feedback(5).drive.link is Link.LOST and host.feedback(5).load.link is Link.OK
    run(faults, range(6, 10), None, bench, host)
    fb = host.feedback(9).drive
    assert fb.link is Link.OK and fb.answered_tick == 9 - 5


def bench_ctrl(fault, target, param, duration):
    """A BENCH_CTRL frame encoded by cantools with the CRC from the independent reference."""
    spec = PROTOCOL.frame("BENCH_CTRL")
    codes = {name: {v: k for k, v in spec.signal(name).choices.items()}
             for name in ("CommFault", "CommTarget")}
    payload = bytearray(spec.message.encode(dict(
        CRC=0, Counter=0, CommFault=codes["CommFault"][fault], OpenPhaseMask=0, ApplyPhaseMask=0,
        CommTarget=codes["CommTarget"][target], CommParam=param, CommDuration=duration)))
    payload[spec.crc_byte] = e2e_p01_crc(spec.data_id, bytes(payload), spec.crc_byte)
    return can.Message(arbitration_id=spec.frame_id, data=bytes(payload), is_extended_id=False)


def test_bench_ctrl_duration_zero_lasts_until_none():
    bench = BenchNode()

    def control(fault, target):
        def event(faults, tick):
            assert bench.receive(bench_ctrl(fault, target, 1, 0), tick) is Verdict.GOOD
            for ctrl in bench.take_controls():
                faults.apply_control(ctrl, tick)
        return event

    faults = FeedbackFaults()
    ticks = range(11)
    seen = run(faults, ticks, {3: control("DROP", "DRIVE"), 8: control("NONE", "NONE")}, bench)
    # ticks 3..7 dropped: tick 8's counter is 6 past tick 2's, 5 lost
    assert pattern(seen, "DRIVE_FB", ticks) == "GGG.....SGG"
    assert [n for _, f, v, n, _ in seen if v is Verdict.SKIPPED_COUNTER] == [5]
    assert faults.injected["DROP"] == 5 and faults.active is None


def test_active_describes_the_fault():
    faults = FeedbackFaults()
    faults.arm("delay", "load", 4, 20, 7)
    text = str(faults.active)
    assert "DELAY" in text and "LOAD" in text and "4 ticks" in text and "27" in text
    assert faults.process([], 26) == [] and faults.active is not None
    assert faults.process([], 27) == [] and faults.active is None


@pytest.mark.parametrize("target,hit", [
    ("DRIVE", {"DRIVE_FB", "DRIVE_FB2"}), ("LOAD", {"LOAD_FB"}),
    ("BOTH", {"DRIVE_FB", "DRIVE_FB2", "LOAD_FB"}), ("NONE", set()),
])
def test_target_selection(target, hit):
    faults = FeedbackFaults()
    ticks = range(11)  # DRIVE_FB2 at ticks 0 and 10
    seen = run(faults, ticks, {0: arm("CORRUPT_CRC", target, 1, 0)})
    for frame in FEEDBACK:
        got = {v for _, f, v, _, _ in seen if f == frame}
        assert got == ({Verdict.BAD_CRC} if frame in hit else {Verdict.GOOD}), frame
    cmd = HostDrivers().command(0, 1.0, 1.0, True, True, False)  # not a feedback frame
    assert faults.process([cmd], 11) == [cmd]


def test_restart_counts_from_zero():
    # tick 4 sent counter 4; after the restart tick 5 sends 0: (0 - 4) mod 15 = 11 → 10 lost
    ticks = range(8)
    seen = run(FeedbackFaults(), ticks, {5: lambda faults, tick: faults.restart("DRIVE")})
    assert pattern(seen, "DRIVE_FB", ticks) == "GGGGGSGG"
    assert pattern(seen, "LOAD_FB", ticks) == "G" * 8
    assert [n for _, f, v, n, _ in seen if v is Verdict.SKIPPED_COUNTER] == [10]
    assert [int(decode(m)["Counter"]) for _, m in drive_fb(seen)][4:] == [4, 0, 1, 2]


@pytest.mark.parametrize("args", [("JAM", "DRIVE", 1, 0), ("DROP", "HOST", 1, 0),
                                  ("DROP", "DRIVE", -1, 0), ("DROP", "DRIVE", 1, -5),
                                  (12, "DRIVE", 1, 0)])
def test_bad_arguments_are_refused(args):
    with pytest.raises(ValueError):
        FeedbackFaults().arm(*args, 0)


KIND_NAMES = [str(v) for v in PROTOCOL.frame("BENCH_CTRL").signal("CommFault").choices.values()]
TARGETS = [str(v) for v in PROTOCOL.frame("BENCH_CTRL").signal("CommTarget").choices.values()]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 30), st.sampled_from(KIND_NAMES),
                          st.sampled_from(TARGETS), st.integers(0, 4), st.integers(0, 8)),
                max_size=4))
def test_any_fault_sequence_never_feeds_a_bad_value_and_resyncs(arms):
    # check_host_used (in run) asserts no bad value reaches the host's feedback; once cleared,
    # each frame's first delivery may show the gap, and from the second on all are GOOD
    events = {}
    for tick, kind, target, param, duration in sorted(arms):
        events[tick] = arm(kind, target, param, duration)
    events[32] = arm("NONE", "NONE", 0, 0)
    seen = run(FeedbackFaults(), range(60), events)
    for frame in FEEDBACK:
        after = [v for k, f, v, _, _ in seen if f == frame and k >= 32]
        assert all(v is Verdict.GOOD for v in after[1:]), (frame, after)
