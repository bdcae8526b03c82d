"""A bus recording decides the host's inputs through its receipts (HOST_RECEIPT, bench DBC).

The traces here are built from the host's own recording of a lockstep run, which is the truth of
what it drained at each tick, rearranged into what a recorder on the bus could have written: a
late answer that arrived after the host's drain and before its next command is recorded before
that command, yet the host drained it a tick later. Where a trace cannot say (a lost frame, a
lost receipt, frames in another order), the check must say so at that tick, exit 4, and never
blame the model. Frames are read with python-can and decoded with cantools from the DBC, not
with hil.replay.
"""

from __future__ import annotations

import json
from pathlib import Path

import can
import cantools
import pytest

from enps_drivers.dbc import BENCH_DBC, load_protocol
from hil.cli import main
from hil.replay.check import UNDECIDED, check
from hil.replay.ticks import group_ticks

from replay_helpers import RAMP, frames, wire_without_receipt, write_candump

PROTOCOL = load_protocol()
HOST_CMD, HOST_RECEIPT, DRIVE_FB, DRIVE_FB2, LOAD_FB = (
    PROTOCOL.frame("HOST_CMD").frame_id,
    PROTOCOL.frame("HOST_RECEIPT").frame_id,
    PROTOCOL.frame("DRIVE_FB").frame_id,
    PROTOCOL.frame("DRIVE_FB2").frame_id,
    PROTOCOL.frame("LOAD_FB").frame_id)

DBC = cantools.database.load_file(str(BENCH_DBC))
ANSWERS = (DRIVE_FB, LOAD_FB)          # answer every command (DBC comments)
# Answers held 2 ticks for 300 ticks (drained 3 ticks after their command), and every 7th
# DRIVE_FB with its CRC inverted, which the host drains and rejects: both reach the receipts.
LATE = ("description: late answers and garbage\nevents:\n"
        "  - {t: 0.4, comm: delay, target: both, value: 2, duration: 300}\n"
        "  - {t: 0.8, comm: corrupt_crc, target: drive, value: 7, duration: 200}\n")


@pytest.fixture(scope="module")
def late_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("late")
    (d / "ramp.yaml").write_text(RAMP)
    (d / "late.yaml").write_text(LATE)
    out = d / "run"
    assert main(["sil", "--cycle", str(d / "ramp.yaml"), "--scenario", str(d / "late.yaml"),
                 "--mechanical", "--trace", "--duration", "1.5", "--out", str(out),
                 "--no-figures"]) == 0
    return out


def decode(m: can.Message) -> dict:
    return DBC.get_message_by_frame_id(m.arbitration_id).decode(bytes(m.data),
                                                                   decode_choices=False)


def host_ticks(path: Path) -> list[tuple[list, list]]:
    """(drained, sent) per tick of the host's own recording: drained before the command."""
    ticks, rx = [], []
    for m in frames(path):
        if not m.is_rx and m.arbitration_id == HOST_CMD:
            ticks.append((rx, [m]))
            rx = []
        elif not m.is_rx:
            ticks[-1][1].append(m)
        else:
            rx.append(m)
    return ticks


def late_answers(k: int, drained: list) -> list:
    """The answers drained at tick k to a command older than k-1 (TickEcho: 8 bits)."""
    return [m for m in drained if m.arbitration_id in ANSWERS and (k - 1 - decode(m)["TickEcho"]) % 256]


def bus_order(ticks, early=lambda k: []) -> list:
    """What a bus recorder writes: per tick the drained frames, then the command and the rest of
    the host's output; ``early(k)`` are frames of tick k+1's drain recorded before command k."""
    out, moved = [], set()
    for k, (drained, sent) in enumerate(ticks):
        out += [m for m in drained if id(m) not in moved]
        ahead = early(k)
        moved |= {id(m) for m in ahead}
        out += ahead + sent
    return out


def test_late_answers_recorded_before_the_command_they_follow_are_given_to_the_right_tick(
        late_run, tmp_path):
    ticks = host_ticks(late_run / "frames.blf")
    # a late answer drained at tick k+1 may have reached the bus before command k: every third
    # tick that has one, the recorder writes them there
    early = {k: late_answers(k + 1, ticks[k + 1][0]) if k % 3 == 0 and k + 1 < len(ticks) else []
             for k in range(len(ticks))}
    msgs = bus_order(ticks, lambda k: early[k])
    moved = [k for k, e in early.items() if e]
    assert len(moved) > 50, "the run has too few late answers to test with"
    path = tmp_path / "bus.log"
    write_candump(path, msgs, direction=False)
    # between two commands of this trace is not what the host drained at those ticks
    between, rx = [], []
    for m in msgs:
        if m.arbitration_id == HOST_CMD:
            between.append(rx)
            rx = []
        elif m.arbitration_id in (DRIVE_FB, DRIVE_FB2, LOAD_FB):
            rx.append(bytes(m.data))
    differ = [k for k, (d, _) in enumerate(ticks) if [bytes(m.data) for m in d] != between[k]]
    assert differ and len(differ) >= len(moved)
    res = check(path, late_run / "manifest.json")
    assert res.identical, res.lines()
    assert res.groups.order == "bus" and res.groups.receipts == len(ticks)
    # the same late answers counted as in the host's own recording, and the rejected frames
    own = check(late_run / "frames.blf")
    assert own.identical and res.groups.late == own.groups.late > 0
    assert res.reception == own.reception and res.reception["bad CRC"] > 0


def test_frames_recorded_before_the_hosts_bus_opened_are_not_its_inputs(late_run, tmp_path):
    ticks = host_ticks(late_run / "frames.blf")
    first = ticks[1][0][0]          # a frame of the bench's, recorded before this run began
    stale = [can.Message(timestamp=0.0, arbitration_id=m.arbitration_id, data=m.data,
                         is_extended_id=False) for m in (first, ticks[1][0][1], first)]
    path = tmp_path / "bus.log"
    write_candump(path, stale + bus_order(ticks), direction=False)
    res = check(path, late_run / "manifest.json")
    assert res.identical, res.lines()
    assert res.groups.not_received == 3


def _run_with_backlog(late_run, out: Path, backlog: list) -> None:
    """A lockstep run whose host found ``backlog`` waiting before its first tick, taken as
    hil.host.runtime takes it: received at tick 0 and recorded first."""
    from hil.bench.emulator import Emulator
    from hil.host.tick import HostTick
    from hil.manifest import manifest as make_manifest
    from hil.record import FrameRecorder
    from hil.session.config import session_from_manifest
    from hil.session.lockstep import run_sil
    m = json.loads((late_run / "manifest.json").read_text())
    s = session_from_manifest(m)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=m["options"]["duration"])
    out.mkdir()
    rec = FrameRecorder(out / "frames.blf")
    for f in backlog:
        host.drivers.receive(f, 0)
        rec.write(f, True)
    run_sil(host, Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True), 5000, recorder=rec)
    rec.close()
    (out / "manifest.json").write_text(json.dumps(make_manifest(s, "sil", host)))


def test_a_backlog_drained_before_tick_0_is_tick_0s_input(late_run, tmp_path):
    # garbage on the feedback IDs waiting before the first command: drained, rejected, counted
    backlog = [can.Message(arbitration_id=i, data=bytes([n] * 8), is_extended_id=False)
               for n, i in enumerate((DRIVE_FB, LOAD_FB, DRIVE_FB2, DRIVE_FB))]
    run = tmp_path / "run"
    _run_with_backlog(late_run, run, backlog)
    ticks = host_ticks(run / "frames.blf")
    receipt0 = decode(next(m for m in ticks[0][1] if m.arbitration_id == HOST_RECEIPT))
    assert receipt0["Drained"] == len(backlog)
    assert [bytes(m.data) for m in ticks[0][0]] == [bytes(m.data) for m in backlog]
    # on the bus: a frame from before the host's bus opened, then the backlog and the run
    old = can.Message(arbitration_id=LOAD_FB, data=bytes(8), is_extended_id=False)
    path = tmp_path / "bus.log"
    write_candump(path, [old] + bus_order(ticks), direction=False)
    res = check(path, run / "manifest.json")
    assert res.identical, res.lines()
    own = check(run / "frames.blf")
    assert own.identical and res.reception == own.reception
    assert res.groups.not_received == 1


def _undecided(capsys, path: Path, manifest: Path, tick: int, *options: str) -> str:
    """``hil replay check`` exits 4 naming ``tick``; returns its cause line."""
    assert main(["replay", "check", str(path), "--manifest", str(manifest), *options]) == 4
    out = capsys.readouterr().out
    assert f"cannot decide tick {tick} " in out, out
    cause = next(line for line in out.splitlines() if "cause:" in line)
    assert UNDECIDED in cause and f"at tick {tick}:" in cause and "model change" not in out
    return cause


def test_a_frame_the_recorder_lost_cannot_decide_its_tick(late_run, tmp_path, capsys):
    ticks = host_ticks(late_run / "frames.blf")
    lost_at = 900                         # the host drained this tick's first frame
    lost = ticks[lost_at][0][0]
    msgs = [m for m in bus_order(ticks) if m is not lost]
    write_candump(tmp_path / "bus.log", msgs, direction=False)
    cause = _undecided(capsys, tmp_path / "bus.log", late_run / "manifest.json", lost_at)
    assert "lost" in cause


def test_a_frame_the_host_did_not_receive_cannot_decide_its_tick(late_run, tmp_path, capsys):
    # a DRIVE_FB the recorder saw before command 700 that the host never counted (its socket
    # lost it, or the recorder invented it)
    ticks = host_ticks(late_run / "frames.blf")
    extra = can.Message(arbitration_id=DRIVE_FB, data=bytes(8), is_extended_id=False)
    ticks[700][0].append(extra)
    msgs = bus_order(ticks)
    write_candump(tmp_path / "bus.log", msgs, direction=False)
    _undecided(capsys, tmp_path / "bus.log", late_run / "manifest.json", 701)


def test_a_lost_receipt_cannot_decide_its_tick(late_run, tmp_path, capsys):
    ticks = host_ticks(late_run / "frames.blf")
    ticks[1234] = (ticks[1234][0], [m for m in ticks[1234][1] if m.arbitration_id != HOST_RECEIPT])
    write_candump(tmp_path / "bus.log", bus_order(ticks), direction=False)
    cause = _undecided(capsys, tmp_path / "bus.log", late_run / "manifest.json", 1234)
    assert "HOST_RECEIPT" in cause


def test_a_trace_without_receipts_cannot_decide_its_first_tick(late_run, tmp_path, capsys):
    # what a recording of protocol 1 (no receipts) looks like to this protocol's replay
    msgs = [m for m in bus_order(host_ticks(late_run / "frames.blf"))
            if m.arbitration_id != HOST_RECEIPT]
    write_candump(tmp_path / "bus.log", msgs, direction=False)
    _undecided(capsys, tmp_path / "bus.log", late_run / "manifest.json", 0)


def test_frames_in_another_order_cannot_decide_their_tick(late_run, tmp_path, capsys):
    # the host drained DRIVE_FB, LOAD_FB, DRIVE_FB2 answering command 1410 (DBC: DRIVE_FB2
    # answers the commands whose Tick is a multiple of 10); a misordered file has DRIVE_FB2
    # before that command, so the tick's frames end with another one
    ticks = host_ticks(late_run / "frames.blf")
    k = 1410
    assert [m.arbitration_id for m in ticks[k + 1][0]] == [DRIVE_FB, LOAD_FB, DRIVE_FB2]
    slow = ticks[k + 1][0][-1]
    assert decode(slow)["TickEcho"] == k % 256
    msgs = bus_order(ticks, lambda j: [slow] if j == k else [])
    after = msgs[msgs.index(slow) + 1]
    assert after.arbitration_id == HOST_CMD and decode(after)["Tick"] == k
    write_candump(tmp_path / "bus.log", msgs, direction=False)
    cause = _undecided(capsys, tmp_path / "bus.log", late_run / "manifest.json", k + 1)
    assert "LastDigest" in cause and "reordered" in cause    # found by the receipt's digest


def test_the_hosts_own_recording_with_a_frame_removed_is_incomplete_not_a_model_change(
        late_run, tmp_path, capsys):
    msgs = frames(late_run / "frames.blf")
    ticks = host_ticks(late_run / "frames.blf")
    lost = ticks[1000][0][-1]
    path = tmp_path / "own.blf"
    with can.Logger(str(path)) as log:
        for m in msgs:
            if not (m.is_rx and m.timestamp == lost.timestamp and m.data == lost.data):
                log.on_message_received(m)
    assert len(frames(path)) == len(msgs) - 1
    # one frame fewer than the run wrote: the trace is not the whole run (exit 3) ...
    assert main(["replay", "check", str(path), "--manifest", str(late_run / "manifest.json")]) == 3
    assert "frames its run wrote" in capsys.readouterr().out
    # ... and the part there cannot decide the tick that lost it
    cause = _undecided(capsys, path, late_run / "manifest.json", 1000, "--allow-partial")
    assert "not those the host counted" in cause


def test_without_a_receipt_in_the_mapping_the_frames_between_two_commands_are_one_drain(
        late_run, tmp_path):
    # another bench's protocol may have no receipt: bus order only, answers paired by TickEcho
    wire = wire_without_receipt(tmp_path)
    assert wire.receipt_id is None
    ticks = host_ticks(late_run / "frames.blf")
    got = {g.k: [bytes(m.data) for m in g.drained]
           for g in group_ticks(bus_order(ticks), wire, "bus")}
    assert got == {k: [bytes(m.data) for m in d] for k, (d, _) in enumerate(ticks)}
