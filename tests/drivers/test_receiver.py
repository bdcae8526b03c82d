"""Every reception class with crafted frames: none raises, none lets a bad value through.

Bad frames are built by hand from good ones; where a frame must carry a valid CRC around a bad
value, the CRC comes from the independent reference in helpers.py.
"""

import can
import pytest
from hypothesis import given, settings, strategies as st

from enps_drivers.dbc import load_protocol
from enps_drivers.host import HostDrivers, Link
from enps_drivers.receiver import Verdict
from helpers import e2e_p01_crc

PROTOCOL = load_protocol()


@pytest.fixture
def host():
    return HostDrivers()


@pytest.fixture
def bench():
    from enps_drivers.bench_node import BenchNode
    return BenchNode()


DRIVE = dict(speed=50.0, torque=1.5, state="RUNNING", open_phase_mask=0, ftc_active=False)


def drive_fb(bench, tick, **changes):
    return bench.drive_fb(tick, **{**DRIVE, **changes})


def crafted(frame, **values):
    """A frame encoded by cantools without range checks, with a valid CRC from the reference."""
    spec = PROTOCOL.frame(frame)
    payload = bytearray(spec.message.encode({"CRC": 0, **values}, strict=False))
    payload[spec.crc_byte] = e2e_p01_crc(spec.data_id, bytes(payload), spec.crc_byte)
    return can.Message(arbitration_id=spec.frame_id, data=bytes(payload), is_extended_id=False)


def test_good_frames_are_used(host, bench):
    assert host.receive(drive_fb(bench, 0), 1) is Verdict.GOOD
    fb = host.feedback(1).drive
    assert fb.link is Link.OK and fb.age == 0 and fb.speed == pytest.approx(50.0, abs=0.011)


@pytest.mark.parametrize("kind,verdict", [
    ("error", Verdict.ERROR_FRAME), ("fd", Verdict.FD_FRAME), ("remote", Verdict.REMOTE_FRAME),
    ("extended", Verdict.EXTENDED_ID), ("unknown", Verdict.UNKNOWN_ID),
    ("not_consumed", Verdict.NOT_CONSUMED), ("short", Verdict.WRONG_DLC),
    ("long_dlc", Verdict.WRONG_DLC), ("bitflip", Verdict.BAD_CRC), ("crcflip", Verdict.BAD_CRC),
])
def test_bad_frames_are_dropped_and_counted(host, bench, kind, verdict):
    good = drive_fb(bench, 0)
    assert host.receive(good, 0) is Verdict.GOOD
    msg = drive_fb(bench, 1, speed=-200.0)
    data = bytes(msg.data)
    bad = {
        "error": can.Message(arbitration_id=0, is_error_frame=True, data=data),
        "fd": can.Message(arbitration_id=msg.arbitration_id, is_fd=True, data=data,
                          is_extended_id=False),
        "remote": can.Message(arbitration_id=msg.arbitration_id, is_remote_frame=True, dlc=8,
                              is_extended_id=False),
        "extended": can.Message(arbitration_id=msg.arbitration_id, data=data, is_extended_id=True),
        "unknown": can.Message(arbitration_id=0x555, data=data, is_extended_id=False),
        "not_consumed": host.command(0, 1.0, 1.0, True, True, False),  # the host's own frame
        "short": can.Message(arbitration_id=msg.arbitration_id, data=data[:7], is_extended_id=False),
        "long_dlc": (msg.arbitration_id, data + b"\x00"),
        "bitflip": can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False,
                               data=data[:5] + bytes([data[5] ^ 0x10]) + data[6:]),
        "crcflip": can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False,
                               data=bytes([data[0] ^ 0x01]) + data[1:]),
    }[kind]
    assert host.receive(bad, 5) is verdict
    assert host.receiver.counts[verdict] == 1
    fb = host.feedback(5).drive
    assert fb.speed == pytest.approx(50.0, abs=0.011)  # the bad value never replaced the good one
    assert fb.age == 5                                   # and the last good value kept its age


def test_repeated_counter(host, bench):
    msg = drive_fb(bench, 0)
    assert host.receive(msg, 0) is Verdict.GOOD
    assert host.receive(msg, 1) is Verdict.REPEATED_COUNTER
    assert host.feedback(1).drive.age == 1


def test_skipped_counter_reports_lost_frames_then_resyncs(host, bench):
    assert host.receive(drive_fb(bench, 0), 0) is Verdict.GOOD
    drive_fb(bench, 1)
    drive_fb(bench, 2)  # two frames lost on the way
    assert host.receive(drive_fb(bench, 3, speed=-7.0), 3) is Verdict.SKIPPED_COUNTER
    assert host.last_reception.lost == 2 and host.receiver.lost["DRIVE_FB"] == 2
    assert host.feedback(3).drive.speed == pytest.approx(50.0, abs=0.011)
    assert host.receive(drive_fb(bench, 4, speed=-8.0), 4) is Verdict.GOOD
    assert host.feedback(4).drive.speed == pytest.approx(-8.0, abs=0.011)


def test_counter_wraps_after_14(host, bench):
    # E2E profile 1: counters 0..14 then 0 again, all in sequence
    verdicts = [host.receive(drive_fb(bench, k), k) for k in range(40)]
    assert verdicts == [Verdict.GOOD] * 40


GOOD_FB = dict(Counter=1, State=2, TickEcho=1, OpenPhaseMask=0, FtcActive=0, ShaftSpeed=0.0,
               MotorTorque=0.0)


@pytest.mark.parametrize("change", [dict(ShaftSpeed=3000.1), dict(ShaftSpeed=-3000.1),
                                    dict(MotorTorque=30.001), dict(State=9), dict(Counter=15)])
def test_out_of_range_with_valid_crc(host, bench, change):
    # docs/design/protocol.md: speed ±3000 rpm, torque ±30 N·m; states INIT..ESTOP; counter 0..14
    assert host.receive(drive_fb(bench, 0), 0) is Verdict.GOOD
    assert host.receive(crafted("DRIVE_FB", **{**GOOD_FB, **change}), 1) is Verdict.OUT_OF_RANGE
    fb = host.feedback(1).drive
    assert fb.speed == pytest.approx(50.0, abs=0.011) and fb.state == "RUNNING"


def test_link_never_seen_ok_lost(host, bench):
    # docs/design/reception.md: lost when the last good frame is older than the timeout (3 ticks)
    assert host.feedback(0).drive.link is Link.NEVER_SEEN
    host.receive(drive_fb(bench, 0), 10)
    assert [host.feedback(t).drive.link for t in (10, 13, 14)] == [Link.OK, Link.OK, Link.LOST]
    assert host.receive(drive_fb(bench, 1), 15) is Verdict.GOOD
    assert host.feedback(15).drive.link is Link.OK


FUZZ_HOST = HostDrivers()


@settings(max_examples=400, deadline=None)
@given(frame_id=st.sampled_from([f.frame_id for f in PROTOCOL.frames] + [0x7FF, 0x1FFFFFFF]),
       data=st.binary(max_size=8), extended=st.booleans(), remote=st.booleans(),
       error=st.booleans(), fd=st.booleans())
def test_fuzz_never_raises_and_only_valid_crc_passes(frame_id, data, extended, remote, error, fd):
    host = FUZZ_HOST
    if frame_id > 0x7FF:
        extended = True
    msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=extended,
                      is_remote_frame=remote and not fd, is_error_frame=error, is_fd=fd,
                      check=False)
    verdict = host.receive(msg, 0)
    if verdict is Verdict.GOOD:
        assert not (extended or remote or error or fd) and len(data) == 8
        spec = PROTOCOL.by_id(frame_id)
        assert "HOST" in spec.receivers
        assert data[spec.crc_byte] == e2e_p01_crc(spec.data_id, data, spec.crc_byte)


# -- plausibility of answers: the TickEcho must name a command this host sent ----------------
# drivers/bench.dbc: HOST_CMD.Tick is the host tick modulo 2^16, every feedback frame's TickEcho
# the low 8 bits of the Tick it answers. An answer drained at tick k to the command of tick j is
# kept while its data age k - 1 - j is within the link timeout (profiles/host.yaml
# supervisor.link_timeout_ticks, 3 by default; the supervisor loses a controller beyond it).

def answer(echo_tick, counter=None, **changes):
    """A DRIVE_FB with TickEcho = echo_tick mod 256 and a valid CRC from the reference."""
    values = {**GOOD_FB, "TickEcho": echo_tick & 0xFF, "State": 2, "ShaftSpeed": 477.5,
              **changes}
    if counter is not None:
        values["Counter"] = counter
    return crafted("DRIVE_FB", **values)


def commanded(host, ticks):
    for k in ticks:
        host.command(k, 0.0, 0.0, False, False, False)
    return host


@pytest.mark.parametrize("timeout,lag,verdict", [
    (3, 0, Verdict.GOOD), (3, 3, Verdict.GOOD), (3, 4, Verdict.IMPLAUSIBLE_ECHO),
    (3, 200, Verdict.IMPLAUSIBLE_ECHO),
    (50, 50, Verdict.GOOD), (50, 51, Verdict.IMPLAUSIBLE_ECHO),
])
def test_an_answer_is_kept_while_its_command_is_within_the_link_timeout(timeout, lag, verdict):
    host = commanded(HostDrivers(timeout_ticks=timeout), range(300, 600))  # sent up to 599
    k = 600                                     # drained before the command of tick 600
    assert host.receive(answer(k - 1 - lag, counter=1), k) is verdict
    fb = host.feedback(k).drive
    if verdict is Verdict.GOOD:
        assert fb.answered_tick == k - 1 - lag and fb.speed == pytest.approx(50.0, abs=0.011)
    else:
        assert fb.link is Link.NEVER_SEEN and fb.speed is None       # nothing was used
        assert host.receiver.frame_counts["DRIVE_FB"][verdict] == 1


def test_an_echo_of_a_tick_never_sent_is_rejected():
    # the host sent ticks 0..9 and 20..29 (a gap it never commanded): echo 15 names nothing
    host = commanded(HostDrivers(timeout_ticks=20), [*range(10), *range(20, 30)])
    assert host.receive(answer(15, counter=1), 30) is Verdict.IMPLAUSIBLE_ECHO
    assert host.receive(answer(29, counter=1), 30) is Verdict.GOOD


def test_the_echo_is_matched_across_the_8_and_16_bit_wraps(bench):
    # ticks 65,530..65,545: HOST_CMD.Tick goes 65535 → 0, TickEcho 255 → 0 at host tick 65,536.
    # The bench node reads the Tick from each HOST_CMD it got and echoes its low byte.
    host = HostDrivers()
    for k in range(65_530, 65_546):
        cmd = host.command(k, 10.0, 0.0, True, True, False)
        assert bench.receive(cmd, k) is Verdict.GOOD
        fb = bench.drive_fb(bench.command.tick, **DRIVE)
        assert host.receive(fb, k + 1) is Verdict.GOOD
        assert host.feedback(k + 1).drive.answered_tick == k
    # an answer to 65,535 (echo 255) drained at 65,546 is 10 ticks old: beyond 3
    assert host.receive(answer(65_535, counter=2), 65_546) is Verdict.IMPLAUSIBLE_ECHO


def test_an_answer_older_than_the_last_good_one_is_rejected():
    # a controller answers each command once, in order (bench.dbc comment on HOST_CMD)
    host = commanded(HostDrivers(), range(10))
    assert host.receive(answer(9, counter=0), 10) is Verdict.GOOD
    # in the window and in counter sequence, but answering a command before the last answer
    assert host.receive(answer(8, counter=1, ShaftSpeed=-477.5), 10) \
        is Verdict.IMPLAUSIBLE_ECHO
    assert host.receive(answer(9, counter=2, ShaftSpeed=-477.5), 10) \
        is Verdict.IMPLAUSIBLE_ECHO                                  # nor the same one again
    fb = host.feedback(10).drive
    assert fb.speed == pytest.approx(50.0, abs=0.011) and fb.answered_tick == 9
    assert host.receiver.counts[Verdict.IMPLAUSIBLE_ECHO] == 2


def test_a_duplicate_keeps_its_counter_class(bench):
    host = commanded(HostDrivers(), range(5))
    msg = bench.drive_fb(4, **DRIVE)
    assert host.receive(msg, 5) is Verdict.GOOD
    assert host.receive(msg, 5) is Verdict.REPEATED_COUNTER


def test_an_implausible_frame_leaves_the_counter_reference_alone():
    # a CRC passed by chance must not make the controller's next frame look repeated or skipped
    host = commanded(HostDrivers(), range(10))
    assert host.receive(answer(9, counter=3), 10) is Verdict.GOOD
    host.command(10, 0.0, 0.0, False, False, False)
    assert host.receive(answer(100, counter=4), 11) is Verdict.IMPLAUSIBLE_ECHO
    assert host.receive(answer(10, counter=4, ShaftSpeed=-477.5), 11) is Verdict.GOOD
    assert host.feedback(11).drive.speed == pytest.approx(-50.0, abs=0.011)


def test_every_answer_frame_is_checked_the_slow_one_included(bench):
    # DRIVE_FB2 and LOAD_FB carry a TickEcho too (bench.dbc)
    host = commanded(HostDrivers(), range(10, 21))
    for msg in (bench.drive_fb2(5, 0.0, 0.0, 60.0, 20.0), bench.load_fb(5, 0.0, 30.0, 0.0,
                                                                         "RUNNING")):
        assert host.receive(msg, 21) is Verdict.IMPLAUSIBLE_ECHO
    for msg in (bench.drive_fb2(20, 0.0, 0.0, 60.0, 20.0), bench.load_fb(20, 0.0, 30.0, 0.0,
                                                                          "RUNNING")):
        assert host.receive(msg, 21) is Verdict.GOOD


def test_before_its_first_command_the_host_has_nothing_to_check_against(host, bench):
    # documented limit (drivers/receiver.py): the rule starts with the first command sent
    assert host.receive(drive_fb(bench, 77), 0) is Verdict.GOOD


def test_a_host_taking_answers_only_takes_nothing_before_its_first_command(bench):
    # what a host drains before its first command (a babbler's backlog, a previous run's
    # answers) cannot answer it
    host = HostDrivers(answers_only=True)
    assert host.receive(drive_fb(bench, 0), 0) is Verdict.IMPLAUSIBLE_ECHO
    assert host.feedback(0).drive.link is Link.NEVER_SEEN
    host.command(0, 0.0, 0.0, False, False, False)
    assert host.receive(drive_fb(bench, 0), 1) is Verdict.GOOD


def slow_answer(echo_tick, counter=1):
    """A DRIVE_FB2 echoing ``echo_tick`` (values inside the DBC ranges)."""
    return crafted("DRIVE_FB2", Counter=counter, TickEcho=echo_tick & 0xFF, WindingTemp=40,
                   IqMain=1.0, IqSec=0.0, DcBusVoltage=60.0)


@pytest.mark.parametrize("host_tick, verdict", [
    (590, Verdict.GOOD), (591, Verdict.IMPLAUSIBLE_ECHO), (595, Verdict.IMPLAUSIBLE_ECHO),
    # past the 16-bit wrap the Tick sent is host tick - 65,536: 65,546 went out as 10, a
    # multiple of 10, 65,540 as 4 (bench.dbc: HOST_CMD.Tick 0..65535)
    (65_546, Verdict.GOOD), (65_540, Verdict.IMPLAUSIBLE_ECHO),
])
def test_a_slow_frame_answers_only_commands_whose_tick_is_a_multiple_of_its_period(
        host_tick, verdict):
    # bench.dbc: DRIVE_FB2 CycleTicks 10, sent with the answers to Ticks that are multiples of 10
    host = commanded(HostDrivers(timeout_ticks=12), range(host_tick - 5, host_tick + 1))
    assert host.receive(slow_answer(host_tick), host_tick + 1) is verdict
