"""Host drivers: SI in, frames out (checked with cantools), feedback in, SI out."""

import math

import can
import pytest

from enps_drivers.bench_node import BenchNode
from enps_drivers.codec import EncodeError
from enps_drivers.dbc import load_protocol
from enps_drivers.host import HostDrivers, Link
from enps_drivers.receiver import Verdict
from helpers import e2e_p01_crc

PROTOCOL = load_protocol()
RPM = 60 / (2 * math.pi)  # rpm per rad/s, by definition


def decode(msg):
    spec = PROTOCOL.by_id(msg.arbitration_id)
    return spec, spec.message.decode(bytes(msg.data), decode_choices=False)


def test_command_frame():
    host = HostDrivers()
    msg = host.command(70000, 100.0, -12.5, True, False, True)
    assert isinstance(msg, can.Message) and not msg.is_extended_id and msg.dlc == 8
    spec, v = decode(msg)
    assert spec.name == "HOST_CMD"
    assert v["SpeedRef"] == pytest.approx(100.0 * RPM, abs=0.05)    # 0.1 rpm resolution
    assert v["LoadTorqueRef"] == pytest.approx(-12.5, abs=0.0005)   # 1 mN·m resolution
    assert (v["DriveEnable"], v["LoadEnable"], v["FtcEnable"]) == (1, 0, 1)
    assert v["Tick"] == 70000 % 65536                                # 16-bit wrapping tick
    assert msg.data[spec.crc_byte] == e2e_p01_crc(spec.data_id, bytes(msg.data), spec.crc_byte)


def test_command_counter_runs_0_to_14():
    host = HostDrivers()
    counters = [decode(host.command(k, 0.0, 0.0, False, False, False))[1]["Counter"]
                for k in range(32)]
    assert counters == [k % 15 for k in range(32)]


@pytest.mark.parametrize("speed,tl", [(float("nan"), 0.0), (0.0, float("nan")), (400.0, 0.0),
                                      (0.0, 30.5)])
def test_bad_command_is_refused_and_costs_no_counter(speed, tl):
    # 400 rad/s = 3820 rpm, above the ±3000 rpm of the DBC; 30.5 N·m above ±30 N·m
    host = HostDrivers()
    with pytest.raises(EncodeError):
        host.command(0, speed, tl, True, True, False)
    assert decode(host.command(1, 0.0, 0.0, True, True, False))[1]["Counter"] == 0


def test_closed_loop_with_bench_node():
    host, bench = HostDrivers(), BenchNode()
    for k in range(1, 31):
        assert bench.receive(host.command(k, 80.0, 3.0, True, True, False), k) is Verdict.GOOD
        cmd = bench.command
        assert cmd.speed_ref == pytest.approx(80.0, abs=0.1 / RPM)
        for msg in bench.answer(cmd.tick,
                                drive=dict(speed=cmd.speed_ref, torque=2.0, state="RUNNING",
                                           open_phase_mask=0b00101, ftc_active=True),
                                load=dict(i_a=-4.2, v_a=31.0, torque=cmd.tl, state="RUNNING"),
                                drive_slow=dict(iq_main=3.3, iq_sec=-0.4, v_dc=60.0,
                                                winding_temp=41.0)):
            assert host.receive(msg, k + 1) is Verdict.GOOD
    fb = host.feedback(31)
    d, l = fb.drive, fb.load
    assert d.link is Link.OK and d.age == 0 and d.answered_tick == 30
    assert d.speed == pytest.approx(80.0, abs=0.1 / RPM) and d.torque == pytest.approx(2.0)
    assert d.state == "RUNNING" and d.open_phase_mask == 0b00101 and d.ftc_active is True
    # DRIVE_FB2 answers only ticks that are multiples of 10: the last was tick 30
    assert d.iq_main == pytest.approx(3.3) and d.v_dc == pytest.approx(60.0)
    assert d.ages["DRIVE_FB2"] == 0
    assert l.link is Link.OK and l.i_a == pytest.approx(-4.2) and l.torque == pytest.approx(3.0)
    assert fb.counts[Verdict.GOOD] == 30 * 2 + 3


def test_answered_tick_across_the_8_bit_echo_wrap():
    host, bench = HostDrivers(), BenchNode()
    host.receive(bench.drive_fb(254, 0.0, 0.0, "READY", 0, False), 258)
    assert host.feedback(258).drive.answered_tick == 254


def test_slow_frame_timeout_scales_with_its_period():
    host, bench = HostDrivers(), BenchNode()
    host.receive(bench.drive_fb2(0, 0.0, 0.0, 60.0, 20.0), 0)
    host.receive(bench.drive_fb(0, 0.0, 0.0, "READY", 0, False), 29)
    assert host.feedback(30).drive.link is Link.OK   # only the main frame decides the link
    assert host.feedback(30).drive.ages["DRIVE_FB2"] == 30


def test_estop_reaches_bench_whatever_its_counter():
    host, bench = HostDrivers(), BenchNode()
    stop = host.estop("OPERATOR")
    assert bench.receive(stop, 0) is Verdict.GOOD and bench.estop_reason == "OPERATOR"
    bench.estop_reason = None
    assert bench.receive(stop, 1) is Verdict.GOOD and bench.estop_reason == "OPERATOR"
    with pytest.raises(ValueError):
        host.estop("BORED")


def test_bench_ctrl_decoded():
    bench = BenchNode()
    spec = PROTOCOL.frame("BENCH_CTRL")
    payload = bytearray(spec.message.encode(dict(
        CRC=0, Counter=0, CommFault=2, OpenPhaseMask=0b00011, ApplyPhaseMask=1, CommTarget=1,
        CommParam=5, CommDuration=100)))
    payload[spec.crc_byte] = e2e_p01_crc(spec.data_id, bytes(payload), spec.crc_byte)
    assert bench.receive((spec.frame_id, bytes(payload)), 7) is Verdict.GOOD
    (ctrl,) = bench.take_controls()
    assert (ctrl.comm_fault, ctrl.comm_target, ctrl.comm_param, ctrl.comm_duration,
            ctrl.open_phase_mask) == ("DELAY", "DRIVE", 5, 100, 0b00011)


def test_bench_refuses_out_of_range_feedback():
    with pytest.raises(EncodeError, match="DRIVE_FB.ShaftSpeed"):
        BenchNode().drive_fb(0, 400.0, 0.0, "RUNNING", 0, False)  # 3820 rpm > 3000 rpm
