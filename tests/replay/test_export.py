"""replay export: one CSV row per frame, MF4 channels per DBC frame; decoded values checked
against cantools' own decoding of the same payloads (an independent implementation), unknown
frames kept raw."""

from __future__ import annotations

import csv
import itertools

import can
import cantools
import pytest
from replay_helpers import frames, write_candump

from enps_drivers.dbc import BENCH_DBC, load_protocol
from hil.cli import main
from hil.replay.export import export
from hil.replay.ticks import Wire, group_ticks

PROTOCOL = load_protocol()
HOST_CMD = PROTOCOL.frame("HOST_CMD").frame_id


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(str(BENCH_DBC))


@pytest.fixture
def with_foreign(run):
    msgs = frames(run / "frames.blf")
    msgs.insert(50, can.Message(timestamp=msgs[50].timestamp, arbitration_id=0x123,
                                data=b"\x01\x02\x03", is_extended_id=False))
    path = run / "foreign.log"
    write_candump(path, msgs)
    return path, msgs


def test_csv_one_row_per_frame_decoded_as_cantools_does(with_foreign, db, tmp_path):
    path, msgs = with_foreign
    res = export(path, tmp_path / "f.csv")
    with open(tmp_path / "f.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(msgs) == res.frames
    for row, m in zip(rows, msgs):
        assert int(row["id"], 16) == m.arbitration_id and row["data"] == bytes(m.data).hex()
        if m.arbitration_id == 0x123:
            assert row["name"] == "" and row["check"] == "unknown ID"
            continue
        want = db.decode_message(m.arbitration_id, bytes(m.data), decode_choices=False)
        name = db.get_message_by_frame_id(m.arbitration_id).name
        assert row["name"] == name and row["check"] == "ok"
        for signal, value in want.items():
            col = next(c for c in row if c.startswith(f"{name}.{signal}"))
            assert float(row[col]) == pytest.approx(value, abs=1e-9)
    assert res.raw == 1


def test_mf4_channels_match_cantools_and_keep_unknown_frames(with_foreign, db, tmp_path):
    asammdf = pytest.importorskip("asammdf")
    path, msgs = with_foreign
    export(path, tmp_path / "f.mf4")
    mdf = asammdf.MDF(str(tmp_path / "f.mf4"))
    cmds = [m for m in msgs if m.arbitration_id == HOST_CMD]
    speed = mdf.get("HOST_CMD.SpeedRef")
    want = [db.decode_message(HOST_CMD, bytes(m.data))["SpeedRef"] for m in cmds]
    assert list(speed.samples) == pytest.approx(want, abs=1e-9)
    assert list(speed.timestamps) == pytest.approx([m.timestamp - msgs[0].timestamp for m in cmds])
    assert speed.unit == "rpm"
    # every frame, the unknown one too, in the bus-logging layout (ASAM MDF: CAN_DataFrame)
    ids = mdf.get("CAN_DataFrame.ID").samples
    assert list(ids) == [m.arbitration_id for m in msgs]
    unknown = list(ids).index(0x123)
    assert mdf.get("CAN_DataFrame.DataLength").samples[unknown] == 3
    assert bytes(mdf.get("CAN_DataFrame.DataBytes").samples[unknown][:3]) == b"\x01\x02\x03"
    mdf.close()


def test_mf4_holds_the_frames_python_can_reads_back_and_replay_check_finds_identical(run, tmp_path):
    pytest.importorskip("asammdf")
    msgs = frames(run / "frames.blf")
    mf4 = run / "frames.mf4"                      # beside the run's manifest.json
    assert main(["replay", "export", str(run / "frames.blf"), "--to", str(mf4)]) == 0
    back = frames(mf4)                            # python-can's own MF4 reader
    assert [(m.arbitration_id, bytes(m.data), m.is_rx, m.is_extended_id) for m in back] == \
        [(m.arbitration_id, bytes(m.data), m.is_rx, m.is_extended_id) for m in msgs]
    assert [m.timestamp for m in back] == pytest.approx([m.timestamp for m in msgs], abs=1e-6)
    assert main(["replay", "check", str(mf4)]) == 0


def test_mf4_reads_back_as_the_trace_decoded_by_cantools(run, db, tmp_path):
    """Every channel of every DBC frame, read back by asammdf: its name, its DBC unit, its
    value-table texts, its samples and a time axis in seconds from the first frame, whose time
    is the measurement's start."""
    asammdf = pytest.importorskip("asammdf")
    from datetime import datetime, timezone
    # a logger's trace: wall-clock timestamps, the first at 2026-12-16 12:00:00.25 UTC
    wall = datetime(2026, 12, 16, 12, 0, 0, 250000, tzinfo=timezone.utc).timestamp()
    msgs = frames(run / "frames.blf")
    shift = wall - msgs[0].timestamp
    for m in msgs:
        m.timestamp += shift
    write_candump(run / "wall.log", msgs)
    assert main(["replay", "export", str(run / "wall.log"), "--to", str(tmp_path / "r.mf4")]) == 0
    mdf = asammdf.MDF(str(tmp_path / "r.mf4"))
    t0 = msgs[0].timestamp
    start = mdf.header.start_time
    assert abs(start - datetime(2026, 12, 16, 12, 0, 0, 250000, tzinfo=timezone.utc)) \
        .total_seconds() < 1e-6
    names = {c.name for g in mdf.groups for c in g.channels}
    firsts = []
    checked = 0
    for message in db.messages:
        sent = [m for m in msgs if m.arbitration_id == message.frame_id]
        if not sent:
            assert f"{message.name}.{message.signals[0].name}" not in names or \
                len(mdf.get(f"{message.name}.{message.signals[0].name}").samples) == 0
            continue
        want = [db.decode_message(message.frame_id, bytes(m.data), decode_choices=False)
                for m in sent]
        for sig in message.signals:
            ch = mdf.get(f"{message.name}.{sig.name}", raw=True)
            assert ch.unit == (sig.unit or "")
            assert list(ch.samples) == pytest.approx([w[sig.name] for w in want], abs=1e-9)
            # candump's log keeps microseconds: the axis is within a microsecond of the trace's
            assert list(ch.timestamps) == pytest.approx([m.timestamp - t0 for m in sent], abs=1e-6)
            if sig.choices:
                texts = mdf.get(f"{message.name}.{sig.name}").samples
                assert [t.decode() for t in texts] == [str(sig.choices[w[sig.name]]) for w in want]
            checked += 1
        firsts.append(ch.timestamps[0])
    assert min(firsts) == 0.0 and checked > 20
    mdf.close()


def test_unknown_export_format_exit_2(run, capsys, tmp_path):
    assert main(["replay", "export", str(run / "frames.blf"), "--to", str(tmp_path / "x.xlsx")]) == 2
    assert "unknown export format" in capsys.readouterr().err


def test_grouping_streams(recorded):
    """group_ticks pulls frames lazily: it works on an endless stream (no list of all frames)."""
    base = frames(recorded / "frames.blf")
    wire = Wire()
    fc = wire.cmd

    def endless():
        for lap in itertools.count():
            for m in base:
                if m.arbitration_id == HOST_CMD and lap:
                    v = fc.decode(bytes(m.data))
                    v["Tick"] = (v["Tick"] + lap * len(base)) % 65536
                    m = can.Message(timestamp=m.timestamp, arbitration_id=HOST_CMD, is_rx=False,
                                    data=fc.encode({k: x for k, x in v.items() if k != "CRC"}),
                                    is_extended_id=False)
                yield m
    groups = list(itertools.islice(group_ticks(endless(), wire), 5000))
    assert len(groups) == 5000
