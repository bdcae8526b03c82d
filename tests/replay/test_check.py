"""replay check: the recorded commands are recomputed bit for bit from the recorded inputs, in
every log format python-can converts the trace to; a changed profile is found at the tick where
the changed quantity first reaches the wire, and named as a config difference.

Expected numbers come from outside hil.replay: frame counts from python-can's own LogReader,
ticks from the cycle definition (conftest.RAMP) and the run's manifest, formats from python-can's
``can.logconvert``."""

from __future__ import annotations

import copy
import gzip
import json
import shutil
import sys

import can
import can.logconvert as logconvert
import pytest

from enps_drivers.codec import Codec
from enps_drivers.dbc import load_protocol
from hil.cli import main
from hil.replay.check import CONFIG, MODEL, VERSION, check
from hil.replay.ticks import GroupStats, Wire, group_ticks

from replay_helpers import (RAMP_RPM_PER_S, RAMP_START_S, frames, manifest, run_tick,
                            wire_without_receipt, write_candump)

PROTOCOL = load_protocol()
HOST_CMD, DRIVE_FB, LOAD_FB = (
    PROTOCOL.frame("HOST_CMD").frame_id,
    PROTOCOL.frame("DRIVE_FB").frame_id,
    PROTOCOL.frame("LOAD_FB").frame_id)


def n_commands(path) -> int:
    return sum(1 for m in frames(path) if m.arbitration_id == HOST_CMD)


def test_sil_trace_is_identical(run):
    res = check(run / "frames.blf")
    assert res.identical and res.first is None
    cmds = n_commands(run / "frames.blf")
    assert res.ticks == cmds == res.groups.commands
    # every host output frame compared: commands, the receipt after each (DBC: HOST_RECEIPT,
    # every tick) and the one BENCH_CTRL of the fault at 0.8 s
    sent = sum(1 for m in frames(run / "frames.blf") if not m.is_rx)
    assert res.compared == sent == 2 * cmds + 1
    assert res.groups.order == "recorded" and res.groups.unpaired == 0


@pytest.mark.parametrize("suffix", [".asc", ".log", ".csv", ".log.gz", ".asc.gz"])
def test_identical_after_logconvert(run, suffix, monkeypatch):
    src = run / "frames.blf"
    plain = run / ("conv" + suffix.removesuffix(".gz"))
    # python -m can.logconvert IN OUT, in this process (its main() reads sys.argv)
    monkeypatch.setattr(sys, "argv", ["logconvert", str(src), str(plain)])
    logconvert.main()
    target = plain
    if suffix.endswith(".gz"):
        target = run / ("conv" + suffix)
        with open(plain, "rb") as f, gzip.open(target, "wb") as g:
            shutil.copyfileobj(f, g)
    res = check(target, run / "manifest.json")
    assert res.identical, res.lines()
    assert res.ticks == n_commands(src)
    # CSV carries no direction: it is replayed in bus order (direction from the DBC)
    assert res.groups.order == ("bus" if suffix == ".csv" else "recorded")


def test_without_receipts_a_recording_is_paired_by_tick_echo(run, tmp_path):
    # A bench protocol without the host receipt (wire_without_receipt): a recorder's file is
    # grouped by bus order alone. No direction; one DRIVE_FB lost, one LOAD_FB written before
    # the command it answers (a misordered file), which is put back after that command.
    msgs = frames(run / "frames.blf")
    cmds = [i for i, m in enumerate(msgs) if m.arbitration_id == HOST_CMD]
    armed = next(n for n, i in enumerate(cmds) if msgs[i].data[1] >> 4 & 1) + 10
    lost = next(i for i in range(cmds[armed], len(msgs)) if msgs[i].arbitration_id == DRIVE_FB)
    load_fb = [i for i, m in enumerate(msgs) if m.arbitration_id == LOAD_FB]
    moved = load_fb[700]
    cmd_before = max(i for i in range(moved) if msgs[i].arbitration_id == HOST_CMD)
    order = [i for i in range(len(msgs)) if i not in (lost, moved)]
    order.insert(order.index(cmd_before), moved)
    path = run / "bus.log"
    write_candump(path, [msgs[i] for i in order], direction=False)
    stats = GroupStats()
    groups = list(group_ticks(frames(path), wire_without_receipt(tmp_path), stats=stats))
    assert stats.order == "bus"
    assert stats.unpaired == 1               # the tick that lacked the lost answer
    assert stats.held == 1                   # the misordered answer, put back
    assert len(groups) == n_commands(run / "frames.blf")
    assert any(m is not None and bytes(m.data) == bytes(msgs[moved].data)
               for g in groups if g.k == _tick(msgs[cmd_before]) + 1 for m in g.drained)


def _tick(cmd: can.Message) -> int:
    return int.from_bytes(cmd.data[2:4], "little")   # DBC: HOST_CMD.Tick at bit 16, 16 bits


def test_the_hosts_own_recording_keeps_an_early_answer_where_the_host_drained_it(run):
    # The same misplaced LOAD_FB, but in the host's own recording (direction kept): that file is
    # the host's processing order, so a frame echoing a command not yet sent (what a babbler's
    # garbage with a passing CRC looks like) must stay in the drain it was recorded in — moving
    # it would make the replayed host classify it at another tick than the run did.
    msgs = frames(run / "frames.blf")
    load_fb = [i for i, m in enumerate(msgs) if m.arbitration_id == LOAD_FB]
    moved = load_fb[700]
    cmd_before = max(i for i in range(moved) if msgs[i].arbitration_id == HOST_CMD)
    order = [i for i in range(len(msgs)) if i != moved]
    order.insert(order.index(cmd_before), moved)
    shuffled = [msgs[i] for i in order]
    # the drain it now sits in: that of the command right after it (the one at cmd_before)
    tick = int.from_bytes(msgs[cmd_before].data[2:4], "little")   # DBC: Tick at bit 16, 16 bits
    stats = GroupStats()
    groups = {g.k: g for g in group_ticks(shuffled, Wire(), stats=stats)}
    assert stats.order == "recorded" and stats.held == 0
    assert any(m is msgs[moved] for m in groups[tick].drained)


def test_changed_cycle_is_a_config_difference_at_the_first_tick_it_reaches_the_wire(run, tmp_path):
    # The same ramp 0.1 s earlier. HOST_CMD.SpeedRef has a 0.1 rpm resolution (DBC): the earlier
    # ramp's reference rounds to a non-zero value at the first tick after its start, 0.2 s into
    # the cycle (500 rpm/s × 1 ms = 0.5 rpm), while the recorded one is still 0.
    early = RAMP_START_S - 0.1
    d = tmp_path / "alt"
    d.mkdir()
    (d / "ramp.yaml").write_text("description: earlier ramp\npoints: [[0, 0], [%g, 0], [%g, 500], "
                                 "[3, 500]]\n" % (early, early + 500 / RAMP_RPM_PER_S))
    res = check(run / "frames.blf", overrides={"cycle": str(d / "ramp.yaml")})
    dt = 1.0 / manifest(run)["rate_hz"]
    assert not res.identical
    assert res.first.tick == run_tick(run) + round(early / dt) + 1
    (sig,) = res.first.signals
    assert (sig.frame, sig.signal, sig.recorded) == ("HOST_CMD", "SpeedRef", 0.0)
    assert sig.recomputed == pytest.approx(RAMP_RPM_PER_S * dt, abs=0.05)
    assert res.cause.kind == CONFIG and any("cycle" in x for x in res.cause.details)


def _tampered_trace(run, tick: int):
    """The trace with HOST_CMD of ``tick`` carrying a different SpeedRef (valid CRC)."""
    codec = Codec()
    fc = codec.by_id[HOST_CMD]
    out = []
    for m in frames(run / "frames.blf"):
        if m.arbitration_id == HOST_CMD and fc.decode(bytes(m.data))["Tick"] == tick:
            v = fc.decode(bytes(m.data))
            v["SpeedRef"] += 12.3
            m.data = bytearray(fc.encode({k: x for k, x in v.items() if k != "CRC"}))
        out.append(m)
    path = run / "tampered.blf"
    with can.Logger(str(path)) as log:
        for m in out:
            log.on_message_received(m)
    return path


def test_tampered_command_is_found_at_its_tick_as_model_change(run):
    path = _tampered_trace(run, 700)
    res = check(path, run / "manifest.json")
    assert res.first.tick == 700
    (sig,) = res.first.signals
    assert sig.signal == "SpeedRef" and sig.recorded - sig.recomputed == pytest.approx(12.3)
    assert res.cause.kind == MODEL


def test_other_versions_are_named(run):
    path = _tampered_trace(run, 700)
    m = manifest(run)
    m2 = copy.deepcopy(m)
    m2["versions"]["numpy"] = "0.0.1"
    (run / "old.json").write_text(json.dumps(m2))
    res = check(path, run / "old.json")
    assert res.cause.kind == VERSION and any("numpy 0.0.1" in x for x in res.cause.details)


def test_stop_request_is_fed_back_at_its_tick(run):
    # A run stopped by SIGINT: the manifest says at which tick the host took the request;
    # without it the replay would go on running the cycle where the run was stopping.
    from hil.host import inputs
    from hil.host.tick import HostTick
    from hil.manifest import manifest as make_manifest
    from hil.record import FrameRecorder
    from hil.session.config import session_from_manifest
    from hil.session.lockstep import run_sil
    from hil.bench.emulator import Emulator
    m = manifest(run)
    s = session_from_manifest(m)
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=m["options"]["duration"])
    emulator = Emulator(s.bench, s.settings.dt, accept_bench_ctrl=True)
    out = run / "stopped"
    out.mkdir()
    rec = FrameRecorder(out / "frames.blf")
    run_sil(host, emulator, 5000, recorder=rec, inputs={600: (inputs.stop("SIGINT"),)})
    rec.close()
    (out / "manifest.json").write_text(json.dumps(make_manifest(s, "sil", host)))
    recorded = json.loads((out / "manifest.json").read_text())["inputs"]
    assert recorded == [{"tick": 600, "kind": "stop", "reason": "OPERATOR_STOP", "text": "SIGINT"}]
    assert check(out / "frames.blf").identical
    # and without the stop request the replay differs right there
    m2 = json.loads((out / "manifest.json").read_text())
    m2["inputs"] = []
    (out / "nostop.json").write_text(json.dumps(m2))
    res = check(out / "frames.blf", out / "nostop.json")
    assert not res.identical and res.first.tick == 600


# -- robustness ----------------------------------------------------------------------------
def test_odd_frames_are_counted_and_the_replay_goes_on(run):
    msgs = frames(run / "frames.blf")
    # a recorder's file (no direction) with frames the host's receive filter keeps out (it
    # passes only the feedback IDs it consumes), recorded before tick 100's command
    i = next(i for i, m in enumerate(msgs) if m.arbitration_id == HOST_CMD and
             Codec().by_id[HOST_CMD].decode(bytes(m.data))["Tick"] == 100)
    t = msgs[i].timestamp
    odd = [can.Message(timestamp=t, arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False),
           can.Message(timestamp=t, arbitration_id=0x321, data=b"\x05" * 8, is_extended_id=False),
           can.Message(timestamp=t, arbitration_id=0x123, is_remote_frame=True, dlc=8,
                       is_extended_id=False),
           can.Message(timestamp=t, arbitration_id=LOAD_FB, is_fd=True, data=bytes(12),
                       is_extended_id=False),
           can.Message(timestamp=t, arbitration_id=DRIVE_FB, data=bytes(8), is_extended_id=True)]
    msgs[i:i] = odd
    msgs.append(can.Message(timestamp=msgs[-1].timestamp, is_error_frame=True))  # after the end
    msgs[1000].timestamp = 0.0                     # a timestamp back in time
    path = run / "odd.log"
    write_candump(path, msgs, direction=False)
    with open(path, "a") as f:
        f.write("(9.999000) can0 18")              # a truncated last line
    res = check(path, run / "manifest.json")
    assert res.identical, res.lines()
    odd_counts = res.counts.odd
    assert odd_counts["error frames"] == 1 and odd_counts["remote frames"] == 1
    assert odd_counts["FD frames"] == 1
    assert odd_counts["timestamps back in time"] == 1
    assert res.counts.incomplete.startswith("unreadable after frame")
    assert res.status == 3                         # a truncated tail is not the whole run
    assert res.groups.not_received == len(odd)     # none reached the host
    assert res.reception.get("unknown ID", 0) == 0


def _one_line_exit_2(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hil: ") and "\n" not in err and "Traceback" not in err
    return err


def test_bad_inputs_are_one_line_exit_2(run, capsys, tmp_path):
    (tmp_path / "notes.log").write_text("this is not a candump log\n")
    assert "not a .log trace" in _one_line_exit_2(
        capsys, ["replay", "check", str(tmp_path / "notes.log"), "--manifest", str(run / "manifest.json")])
    assert "unknown trace format" in _one_line_exit_2(
        capsys, ["replay", "check", str(run / "manifest.json")])
    (tmp_path / "empty.asc").write_text("date Mon Jan 1\nbase hex timestamps absolute\n")
    assert "no CAN frames" in _one_line_exit_2(
        capsys, ["replay", "check", str(tmp_path / "empty.asc"), "--manifest", str(run / "manifest.json")])
    assert "no run manifest" in _one_line_exit_2(
        capsys, ["replay", "check", str(run / "frames.blf"), "--manifest", str(tmp_path / "none.json")])
    assert "no such trace" in _one_line_exit_2(
        capsys, ["replay", "check", str(tmp_path / "none.blf"), "--manifest", str(run / "manifest.json")])


def test_trace_of_another_dbc_is_one_line_exit_2(run, capsys, tmp_path):
    # the same traffic with the command's CRC computed for another data ID: no valid HOST_CMD
    msgs = frames(run / "frames.blf")
    for m in msgs:
        if m.arbitration_id == HOST_CMD:
            m.data[0] ^= 0x5A
    write_candump(tmp_path / "other.log", msgs)
    err = _one_line_exit_2(capsys, ["replay", "check", str(tmp_path / "other.log"),
                                    "--manifest", str(run / "manifest.json")])
    assert f"frame 0x{HOST_CMD:03X}" in err and "CRC" in err
    # and a trace with none of the bench's IDs at all (tests/drivers/data/other_bench.dbc IDs)
    foreign = [can.Message(timestamp=i * 1e-3, arbitration_id=0x200 + i % 3, data=bytes(8),
                           is_extended_id=False) for i in range(500)]
    write_candump(tmp_path / "foreign.log", foreign)
    assert f"frame 0x{HOST_CMD:03X}" in _one_line_exit_2(capsys, ["replay", "check", str(tmp_path / "foreign.log"),
                                                      "--manifest", str(run / "manifest.json")])


def test_cli_exit_status(run, capsys):
    assert main(["replay", "check", str(run / "frames.blf")]) == 0
    assert "identical" in capsys.readouterr().out
    path = _tampered_trace(run, 400)
    assert main(["replay", "check", str(path), "--manifest", str(run / "manifest.json")]) == 1
    out = capsys.readouterr().out
    assert "different at tick 400" in out and "model change" in out
