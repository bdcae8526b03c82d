"""Driving a bench with its own DBC through a YAML mapping (tests/drivers/data/)."""

import math
from pathlib import Path

import can
import pytest

from hil.errors import ConfigError, ProtocolError

from enps_drivers.bench_node import BenchNode
from enps_drivers.busload import bus_load
from enps_drivers.host import HostDrivers, Link
from enps_drivers.mapping import load_mapping
from enps_drivers.receiver import Verdict

DATA = Path(__file__).parent / "data"
MAPPING = DATA / "other_bench_mapping.yaml"
RPM = 60 / (2 * math.pi)  # rpm per rad/s


@pytest.fixture
def host():
    return HostDrivers(load_mapping(MAPPING))


def test_command_spread_over_two_frames(host):
    db = host.mapping.protocol.database
    frames = dict(host.command_payloads(5, 50.0, -2.5, True, False, True))
    inv_cmd, dcl_cmd = db.get_message_by_name("INV_CMD"), db.get_message_by_name("DCL_CMD")
    inv = inv_cmd.decode(frames[inv_cmd.frame_id], decode_choices=False)
    dcl = dcl_cmd.decode(frames[dcl_cmd.frame_id], decode_choices=False)
    assert inv["SpeedSetpoint"] == pytest.approx(50.0 * RPM, abs=0.25)  # 0.5 rpm resolution
    assert (inv["Run"], inv["FaultTolerant"], inv["Mode"]) == (1, 1, 2)
    assert dcl["TorqueSetpoint"] == pytest.approx(-2500)  # mN·m
    assert dcl["Enable"] == 0
    with pytest.raises(ProtocolError):
        host.command(5, 50.0, -2.5, True, False, True)  # one can.Message cannot carry both


def test_feedback_in_si(host):
    db = host.mapping.protocol.database
    status = db.get_message_by_name("INV_STATUS").encode(dict(Speed=955.0, Torque=1500, Status=2))
    load = db.get_message_by_name("DCL_STATUS").encode(dict(Current=-1250, Torque=-800))
    ids = {name: db.get_message_by_name(name).frame_id for name in ("INV_STATUS", "DCL_STATUS")}
    assert host.receive(can.Message(arbitration_id=ids["INV_STATUS"], data=status,
                                    is_extended_id=False),
                        1) is Verdict.GOOD
    assert host.receive((ids["DCL_STATUS"], bytes(load)), 1) is Verdict.GOOD
    fb = host.feedback(2)
    assert fb.drive.speed == pytest.approx(955.0 / RPM) and fb.drive.torque == pytest.approx(1.5)
    assert fb.drive.state == "RUNNING" and fb.drive.link is Link.OK  # the mapping's states: 2
    assert fb.load.i_a == pytest.approx(-1.25) and fb.load.torque == pytest.approx(-0.8)
    assert host.feedback(5).drive.link is Link.LOST  # 3-tick default timeout


def _write(tmp_path, text):
    (tmp_path / "other_bench.dbc").write_bytes((DATA / "other_bench.dbc").read_bytes())
    path = tmp_path / "m.yaml"
    path.write_text(text)
    return path


BASE = MAPPING.read_text()


@pytest.mark.parametrize("change,key", [
    (BASE + "colour: blue\n", "colour"),
    (BASE.replace("speed_ref:", "sped_ref:"), "command.sped_ref"),
    (BASE.replace("INV_STATUS.Speed", "INV_STATUS.Sped"), "drive.speed"),
    (BASE.replace("INV_STATUS.Torque", "NOPE.Torque"), "drive.torque"),
    (BASE.replace("  tl: DCL_CMD.TorqueSetpoint\n", ""), "command.tl"),
    (BASE.replace("  INV_CMD.Mode: 2          # the firmware's \"speed control\" mode\n", ""),
     "constants"),
    (BASE.replace("dbc: other_bench.dbc", "dbc: absent.dbc"), "dbc"),
])
def test_mapping_errors_name_file_and_key(tmp_path, change, key):
    path = _write(tmp_path, change)
    with pytest.raises(ConfigError) as info:
        load_mapping(path)
    assert info.value.key == key and str(path) in str(info.value)


def test_bench_mapping_loads():
    assert load_mapping().command_frames == ("HOST_CMD",)


def test_the_bench_node_speaks_the_mapping(host):
    """The emulator's end reads the split command and answers by the same mapping; what it
    sends is read back with cantools by the DBC's own names."""
    bench = BenchNode(host.mapping)
    db = host.mapping.protocol.database
    inv, dcl = host.command_payloads(0, 50.0, -2.5, True, True, False)
    assert bench.receive(inv, 0) is Verdict.GOOD and bench.command is None   # not complete yet
    assert bench.receive(dcl, 0) is Verdict.GOOD
    cmd = bench.command
    assert cmd.speed_ref == pytest.approx(50.0, abs=0.25 / RPM)   # half the 0.5 rpm LSB
    assert cmd.tl == pytest.approx(-2.5) and cmd.drive_enable and cmd.load_enable
    assert not cmd.ftc_enable
    # INV_CMD lost at the next tick: its last setpoint holds, DCL_CMD's new one is taken
    _, dcl = host.command_payloads(1, 60.0, -1.0, True, True, False)
    bench.receive(dcl, 1)
    assert bench.command.speed_ref == cmd.speed_ref and bench.command.tl == pytest.approx(-1.0)
    frames = bench.answer(1, drive=dict(speed=10.0, torque=0.5, state="RUNNING",
                                        open_phase_mask=0, ftc_active=False),
                          load=dict(i_a=1.5, v_a=20.0, torque=-0.4, state="RUNNING"),
                          drive_slow=dict(iq_main=0.0, iq_sec=0.0, v_dc=60.0, winding_temp=20.0))
    got = {db.get_message_by_frame_id(m.arbitration_id).name:
           db.get_message_by_frame_id(m.arbitration_id).decode(m.data, decode_choices=False)
           for m in frames}
    assert set(got) == {"INV_STATUS", "DCL_STATUS"}
    assert got["INV_STATUS"]["Speed"] == pytest.approx(10.0 * RPM, abs=0.25)
    assert got["INV_STATUS"]["Torque"] == 500 and got["INV_STATUS"]["Status"] == 2  # RUNNING
    assert got["DCL_STATUS"]["Current"] == 1500 and got["DCL_STATUS"]["Torque"] == -400


def test_a_mapping_s_bus_load_is_its_frames():
    """What a run sends: the bench mapping's schedule is the bench DBC's cyclic frames; the
    example's, its two command and two feedback frames of 8 bytes every tick, each at most
    47 + 64 + (34 + 64 - 1) // 4 = 135 bits (Davis et al. 2007, as drivers/busload.py cites)."""
    assert bus_load(1000, mapping=load_mapping()).bits_per_tick == bus_load(1000).bits_per_tick
    other = bus_load(1000, mapping=load_mapping(MAPPING))
    assert other.bits_per_tick == 4 * (47 + 64 + (34 + 64 - 1) // 4)
    assert other.bitrate == 1_000_000      # the example DBC's Baudrate
