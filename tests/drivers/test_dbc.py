"""The bench DBC against the protocol table of docs/design/protocol.md ("Frames")."""

import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import cantools
import pytest

from hil.errors import ProtocolError

from enps_drivers.dbc import BENCH_DBC, load_protocol

PROTOCOL_MD = Path(__file__).resolve().parents[2] / "docs" / "design" / "protocol.md"
# who the table names → DBC nodes: the emulator plays both controllers; bus recorders only listen
NODE = {"host": {"HOST"}, "drive": {"DRIVE"}, "load": {"LOAD"}, "test harness": {"HARNESS"},
        "emulator": {"DRIVE", "LOAD"}, "bus recorders": set(), "CiA 402 load": {"LOAD"}}
# the frames of CiA 301 the table sends to a CiA 402 load, their DLC as CiA 301 lays them out:
# NMT a command specifier and a node ID, SYNC its counter
CIA301_DLC = {"NMT": 2, "SYNC": 1}


def documented_frames() -> dict[int, tuple[str, set, set, bool]]:
    """The frame table of docs/design/protocol.md ("Frames"): ID → (name, senders, receivers,
    cyclic), the independent statement of the protocol the DBC is checked against. A row may
    pair several IDs with as many frames sent by as many nodes (the version answers)."""
    text = PROTOCOL_MD.read_text(encoding="utf-8").split("## Frames", 1)[1].split("\n## ", 1)[0]
    table = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5 or not cells[0].startswith("0x"):
            continue
        ids = [int(i, 16) for i in cells[0].split(",")]
        names = [n.strip() for n in cells[1].split(",")]
        src, dst = (side.split(",") for side in cells[2].split("→"))
        senders = [NODE[n.strip()] for n in src]
        receivers = set().union(*(NODE[n.strip()] for n in dst))
        cyclic = cells[3].startswith("every")
        for i, (frame_id, name) in enumerate(zip(ids, names, strict=True)):
            sender = senders[i] if len(senders) == len(ids) else senders[0]
            table[frame_id] = (name, sender, receivers, cyclic)
    return table


PROTOCOL_TABLE = documented_frames()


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
        assert not f.extended                 # classic CAN, 11-bit IDs
        if f.name in CIA301_DLC:
            assert f.dlc == CIA301_DLC[f.name] and not f.protected
        else:
            assert f.dlc == 8 and f.protected  # the bench protocol's: DLC 8, E2E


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
    ids = [f.data_id for f in load_protocol().frames if f.protected]
    assert len(set(ids)) == len(ids) == len(PROTOCOL_TABLE) - len(CIA301_DLC)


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
