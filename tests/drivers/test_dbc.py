"""The bench DBC against the protocol table of docs/design/protocol.md ("Frames")."""

import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import cantools
import pytest

from hil.errors import ProtocolError

from drivers.dbc import BENCH_DBC, load_protocol

# docs/design/protocol.md frame table: ID, name, sender -> receivers, cyclic or event; plus
# HOST_RECEIPT, protocol 2's addition: for bus recorders, no controller receives it; and the
# version query of the bring-up check with its two answers (event frames).
# The IDs are typed here on purpose: this table is the independent check of the DBC against
# the documented protocol. Everywhere else a frame ID is read from the DBC by name
# (drivers.dbc.load_protocol().frame(NAME).frame_id).
PROTOCOL_TABLE = {
    0x010: ("ESTOP", {"HOST"}, {"DRIVE", "LOAD"}, False),
    0x080: ("HOST_CMD", {"HOST"}, {"DRIVE", "LOAD"}, True),
    0x081: ("HOST_RECEIPT", {"HOST"}, set(), True),
    0x180: ("DRIVE_FB", {"DRIVE"}, {"HOST"}, True),
    0x181: ("DRIVE_FB2", {"DRIVE"}, {"HOST"}, True),
    0x190: ("LOAD_FB", {"LOAD"}, {"HOST"}, True),
    0x7D0: ("VERSION_REQ", {"HOST"}, {"DRIVE", "LOAD"}, False),
    0x7D1: ("DRIVE_VERSION", {"DRIVE"}, {"HOST"}, False),
    0x7D2: ("LOAD_VERSION", {"LOAD"}, {"HOST"}, False),
    0x7E0: ("BENCH_CTRL", {"HARNESS"}, {"DRIVE", "LOAD"}, False),
}


def test_loads_in_cantools_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        db = cantools.database.load_file(str(BENCH_DBC), strict=True)
    assert {m.frame_id for m in db.messages} == set(PROTOCOL_TABLE)


def test_frames_match_design_table():
    protocol = load_protocol()
    assert set(protocol.nodes) == {"HOST", "DRIVE", "LOAD", "HARNESS"}
    for frame_id, (name, senders, receivers, cyclic) in PROTOCOL_TABLE.items():
        f = protocol.by_id(frame_id)
        assert f.name == name
        assert set(f.senders) == senders and set(f.receivers) == receivers
        assert f.cyclic == cyclic
        assert f.dlc == 8 and not f.extended  # classic CAN, 11-bit IDs, DLC 8 (brief)
        assert f.protected


def test_periods():
    # docs/design/protocol.md: HOST_CMD, DRIVE_FB, LOAD_FB every tick; DRIVE_FB2 every 10th tick;
    # the host receipt every tick, after each command
    protocol = load_protocol()
    assert {f.name: f.cycle_ticks for f in protocol.frames if f.cyclic} == {
        "HOST_CMD": 1, "HOST_RECEIPT": 1, "DRIVE_FB": 1, "LOAD_FB": 1, "DRIVE_FB2": 10}
    assert protocol.frame("DRIVE_FB2").cycle_time_ms == 10  # ms at the nominal 1 kHz


@pytest.mark.parametrize("frame,signal", [("HOST_CMD", "SpeedRef"), ("DRIVE_FB", "ShaftSpeed")])
def test_speed_resolution(frame, signal):
    # docs/design/protocol.md: speed to 0.1 rpm over ±3000 rpm
    s = load_protocol().frame(frame).signal(signal)
    assert s.unit == "rpm" and s.scale <= 0.1
    assert s.minimum <= -3000 and s.maximum >= 3000
    assert s.scale * (2 ** (s.length - 1) - 1) >= 3000


@pytest.mark.parametrize("frame,signal", [("HOST_CMD", "LoadTorqueRef"), ("DRIVE_FB", "MotorTorque"),
                                          ("LOAD_FB", "LoadTorque")])
def test_torque_resolution(frame, signal):
    # docs/design/protocol.md: torque to 1 mN·m over ±30 N·m
    s = load_protocol().frame(frame).signal(signal)
    assert s.unit == "N.m" and s.scale <= 0.001
    assert s.minimum <= -30 and s.maximum >= 30
    assert s.scale * (2 ** (s.length - 1) - 1) >= 30


def test_data_ids_are_unique():
    ids = [f.data_id for f in load_protocol().frames]
    assert len(set(ids)) == len(ids)


def test_cantools_dump_lists_every_frame():
    exe = shutil.which("cantools", path=str(Path(sys.executable).parent))
    out = subprocess.run([exe, "dump", str(BENCH_DBC)], capture_output=True, text=True,
                         check=True).stdout
    for name, *_ in PROTOCOL_TABLE.values():
        assert f"Name:           {name}" in out


def test_duplicate_frame_id_is_refused(tmp_path):
    text = BENCH_DBC.read_text(encoding="latin-1").replace("BO_ 385 DRIVE_FB2", "BO_ 384 DRIVE_FB2")
    bad = tmp_path / "dup.dbc"
    bad.write_text(text, encoding="latin-1")
    with pytest.raises(ProtocolError):
        load_protocol(bad)


def test_garbage_and_missing_files_are_protocol_errors(tmp_path):
    bad = tmp_path / "bad.dbc"
    bad.write_text("BO_ this is not a DBC\n")
    with pytest.raises(ProtocolError):
        load_protocol(bad)
    with pytest.raises(ProtocolError, match="no such"):
        load_protocol(tmp_path / "absent.dbc")
