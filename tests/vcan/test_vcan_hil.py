"""``hil bench`` and ``hil run`` as two processes on a real SocketCAN bus, with Debian's can-utils
as witnesses no one here wrote (docs/design/architecture.md, targets).

One run of a short cycle with a phase fault is shared by most tests: ``candump -L`` records the
wire, a stranger sends frames on IDs outside the bench DBC all along, and the emulator keeps
running afterwards for ``canplayer`` and ``cansend``. What the tests expect comes from the
protocol (docs/design/protocol.md: one HOST_CMD per tick, answered by one DRIVE_FB
and one LOAD_FB carrying its tick; a frame with a wrong DLC or a bad CRC is counted and dropped),
the kernel's receive filters (Documentation/networking/can.rst) and the cycle and scenario files
written here.

The guest has one slow CPU (tools/vcan: ~1 ms per round trip; on a busy machine stalls of tens
of ms were seen, and a run once lost its emulator to a longer one), so both processes run at
200 Hz, the host without SCHED_FIFO (spinning at real-time priority on the only CPU would starve
the emulator), and the host profile copy allows 100 ticks (0.5 s) before a controller counts as
lost (the emulator's watchdog: 1 s). These are functional checks, not timing.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import can
import cantools
import pytest
import yaml

from enps_drivers.dbc import load_protocol
from hil.cli import main as hil_main
from vcan_helpers import CAN_CHANNEL, Background, receivers, wait_until

pytestmark = [
    pytest.mark.vcan,
    pytest.mark.skipif(not shutil.which("candump"), reason="needs Debian's can-utils "
                       "(apt-get install can-utils; `tools/vcan prepare` does it as root)"),
]

ROOT = Path(__file__).resolve().parents[2]
CHANNEL = CAN_CHANNEL
BUS = f"socketcan:{CHANNEL}"
HIL = [sys.executable, "-m", "hil"]
RATE_HZ = 200
LINK_TIMEOUT_TICKS = 100
# The bench DBC (drivers/bench.dbc), decoded with cantools rather than the project's codec.
DBC = cantools.database.load_file(str(ROOT / "drivers" / "bench.dbc"))
HOST_CMD, DRIVE_FB, DRIVE_FB2, LOAD_FB = (load_protocol().frame(n).frame_id
                                          for n in ("HOST_CMD", "DRIVE_FB", "DRIVE_FB2", "LOAD_FB"))
FEEDBACK = {DRIVE_FB, DRIVE_FB2, LOAD_FB}
# A stranger on IDs the DBC does not have: 11-bit, the highest 11-bit ID, and a 29-bit one.
STRANGERS = [can.Message(arbitration_id=0x123, data=b"\xde\xad\xbe\xef", is_extended_id=False),
             can.Message(arbitration_id=0x7FF, data=bytes(8), is_extended_id=False),
             can.Message(arbitration_id=0x1ABCDE01, data=b"\x01", is_extended_id=True)]

# An 8 s cycle: rest, a ramp to 500 rpm (the segment the repository's open-phase scenario uses,
# where the faulted drive can carry the load), hold. Phase 1 opens at 5 s, the drive
# reconfigures at 6 s.
CYCLE = {"description": "vcan test: 500 rpm in 3 s, hold", "points": [[0, 0], [1, 0], [4, 500], [8, 500]]}
OPEN_AT_S, RECONFIGURE_AT_S = 5.0, 6.0
SCENARIO = {"description": "vcan test: phase 1 opens, then the drive reconfigures",
            "events": [{"t": OPEN_AT_S, "open_phases": [1]}, {"t": RECONFIGURE_AT_S, "reconfigure": True}]}
PHASE_1 = 0b00001            # OpenPhaseMask bit 0 = phase 1 (the DBC's comment)


def launch(argv, log: Path, env=None) -> Background:
    """A program kept for the whole module, run from the repository's root."""
    return Background(argv, log, env, cwd=ROOT)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """The cycle, the scenario and a host profile copy at 200 Hz, written for this module."""
    d = tmp_path_factory.mktemp("profiles")
    host = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    host["rate_hz"] = RATE_HZ
    host["supervisor"]["link_timeout_ticks"] = LINK_TIMEOUT_TICKS
    paths = {"host": d / "host.yaml", "cycle": d / "short.yaml", "scenario": d / "fault.yaml"}
    for key, data in (("host", host), ("cycle", CYCLE), ("scenario", SCENARIO)):
        paths[key].write_text(yaml.safe_dump(data))
    return paths


# A process here imports numpy, scipy, cantools and python-can through the guest's slow system
# calls; letting Python keep the bytecode it compiles (what it does unless told not to) makes
# every start after the first several seconds shorter.
ENV = {"PYTHONDONTWRITEBYTECODE": ""}


def bench_argv(files) -> list[str]:
    return HIL + ["bench", "--bus", BUS, "--accept-bench-ctrl", "--rate", str(RATE_HZ),
                  "--host", str(files["host"]), "--mechanical", "--watchdog-ms", "1000"]


def run_argv(files, out: Path) -> list[str]:
    return HIL + ["run", "--bus", BUS, "--cycle", str(files["cycle"]), "--scenario",
                  str(files["scenario"]), "--inject", "--host", str(files["host"]),
                  "--out", str(out), "--no-rt"]


def decode(msg: can.Message) -> dict:
    return DBC.get_message_by_frame_id(msg.arbitration_id).decode(bytes(msg.data),
                                                                   decode_choices=False)


def commands(frames) -> list[can.Message]:
    return [m for m in frames if m.arbitration_id == HOST_CMD and not m.is_extended_id]


class WireRun:
    """What the shared run left: its directory, the candump log, the emulator still running."""

    def __init__(self, tmp: Path, files):
        self.tmp, self.out = tmp, tmp / "run"
        self.candump_log = tmp / "candump.log"
        base = receivers()
        self.dump = launch(["stdbuf", "-oL", "candump", "-L", CHANNEL], self.candump_log)
        wait_until(lambda: receivers() > base, 10, "candump listening")
        self.bench = launch(bench_argv(files), tmp / "bench.out", ENV)
        self.bench.wait_output(r"^hil bench: on ", 120)
        self.stranger_sent = 0
        host_err = open(tmp / "host.err", "wb")
        with open(tmp / "host.out", "wb") as host_out, \
                can.Bus(interface="socketcan", channel=CHANNEL) as stranger:
            host = subprocess.Popen(run_argv(files, self.out), stdout=host_out, stderr=host_err,
                                    stdin=subprocess.DEVNULL, cwd=ROOT, env={**os.environ, **ENV})
            try:
                while host.poll() is None:  # the stranger talks all through the run
                    for msg in STRANGERS:
                        stranger.send(msg)
                        self.stranger_sent += 1
                    time.sleep(0.25)
                self.host_exit = host.wait(120)
            finally:
                if host.poll() is None:
                    host.kill()
                host_err.close()
        self.host_stdout = (tmp / "host.out").read_text()
        self.host_stderr = (tmp / "host.err").read_text()
        time.sleep(0.3)  # the emulator's answers to the host's last commands reach candump
        self.dump.stop(grace=15)
        self.summary = json.loads((self.out / "summary.json").read_text())
        self.log = list(can.LogReader(str(self.out / "frames.blf")))
        self.wire = list(can.LogReader(str(self.candump_log)))


@pytest.fixture(scope="module")
def wire_run(tmp_path_factory, files):
    run = WireRun(tmp_path_factory.mktemp("wire"), files)
    yield run
    run.bench.stop(grace=15)
    run.dump.stop(grace=15)


def answered(log: list[can.Message]) -> tuple[int, set[int]]:
    """(commands in the host's log, the ticks j that lack a DRIVE_FB or LOAD_FB answer).

    An answer carries the command's tick in 8 bits (TickEcho) and is drained at tick j+1 or
    later, so the answers to the last tick's command and to the final (leave-safe) one, sent
    after the host's last drain, cannot be in its log: those two are not counted."""
    n, got = -1, {}
    for m in log:
        if not m.is_rx and m.arbitration_id == HOST_CMD:
            n += 1
        elif m.is_rx and m.arbitration_id in (DRIVE_FB, LOAD_FB):
            echo = decode(m)["TickEcho"]
            got.setdefault(n - (n - echo) % 256, set()).add(m.arbitration_id)
    return n + 1, {j for j in range(n - 1) if got.get(j) != {DRIVE_FB, LOAD_FB}}


def test_two_processes_run_the_fault_cycle_to_safe_with_every_tick_on_the_wire(wire_run):
    r = wire_run
    assert r.host_exit == 0, r.host_stdout + r.host_stderr
    assert "hil run: ended SAFE: cycle complete" in r.host_stdout
    assert r.summary["final_mode"] == "SAFE" and not r.summary["failed"]
    # zero bad frames: every frame the host received passed the reception rules
    assert set(r.summary["frame_counts"]) == {"GOOD"}, r.summary["frame_counts"]
    cmds = commands(m for m in r.log if not m.is_rx)
    # one HOST_CMD per tick the host executed, plus its final disabled command, ticks in order
    assert len(cmds) == r.summary["ticks"] + 1
    assert [decode(m)["Tick"] for m in cmds] == [k % 65536 for k in range(len(cmds))]
    n, unanswered = answered(r.log)
    assert n == len(cmds) and not unanswered, f"{len(unanswered)} commands without answers"
    # the scenario reached the bench through BENCH_CTRL: DRIVE_FB reports phase 1 open, then
    # the fault-tolerant references active, and neither before
    drive = [decode(m) for m in r.log if m.is_rx and m.arbitration_id == DRIVE_FB]
    masks = [d["OpenPhaseMask"] for d in drive]
    assert masks[0] == 0 and PHASE_1 in masks
    first_open = masks.index(PHASE_1)
    assert all(mask == PHASE_1 for mask in masks[first_open:])
    ftc = [d["FtcActive"] for d in drive]
    assert ftc[first_open] == 0 and 1 in ftc[first_open:]


def test_kernel_filters_keep_a_strangers_frames_from_both_processes(wire_run):
    r = wire_run
    on_wire = [m for m in r.wire if m.arbitration_id in {s.arbitration_id for s in STRANGERS}]
    assert r.stranger_sent >= 3 * len(STRANGERS) and len(on_wire) == r.stranger_sent
    # the host's socket filters pass only what it consumes: the stranger was never received,
    # so never classified (no UNKNOWN_ID, nothing but GOOD)
    counts = r.summary["frame_counts"]
    assert counts.get("UNKNOWN_ID", 0) == 0 and counts.get("NOT_CONSUMED", 0) == 0
    assert {m.arbitration_id for m in r.log if m.is_rx} <= FEEDBACK
    # the emulator's filters likewise (its counts line, after the other tests, in
    # test_emulator_answers_replayed_commands_and_counts_malformed_ones)


def drains(frames, rx) -> list[list[tuple[int, bytes]]]:
    """Per tick k, the feedback frames between command k-1 and command k, in order; ``rx``
    tells which frames are received ones (the host's log) or all are (a recorder's)."""
    out = [[]]
    for m in frames:
        if m.arbitration_id == HOST_CMD and not m.is_extended_id and not rx(m):
            out.append([])
        elif rx(m) and m.arbitration_id in FEEDBACK and not m.is_extended_id:
            out[-1].append((m.arbitration_id, bytes(m.data)))
    return out[1:]


def test_candump_log_holds_every_command_and_the_project_replay_reads_it(wire_run, capsys):
    r = wire_run
    host_cmds = commands(m for m in r.log if not m.is_rx)
    wire_cmds = commands(r.wire)
    # candump saw exactly the commands the host recorded, byte for byte and in order
    assert [bytes(m.data) for m in wire_cmds] == [bytes(m.data) for m in host_cmds]
    assert all(m.channel == CHANNEL for m in wire_cmds)
    # hil replay check rebuilds the host from the run's manifest and feeds it the frames
    # tick by tick. On the host's own recording (what it drained, in order) it must give back
    # every command bit for bit.
    status = hil_main(["replay", "check", str(r.out / "frames.blf")])
    printed = capsys.readouterr().out
    assert status == 0 and "identical:" in printed, printed
    # On candump's log it has only the bus order: the frames between two commands count as
    # drained at the second. That is what the host drained until the first tick where an
    # answer arrived after the host's drain but before its command (the guest's host takes
    # ~1 ms per tick); up to there the replay must be identical.
    host_drains = drains(r.log, lambda m: m.is_rx)
    bus_drains = drains(r.wire, lambda m: m.arbitration_id != HOST_CMD)
    split = next((k for k, (a, b) in enumerate(zip(host_drains, bus_drains)) if a != b),
                 len(host_drains))
    status = hil_main(["replay", "check", str(r.candump_log), "--manifest",
                       str(r.out / "manifest.json"), "--order", "bus"])
    printed = capsys.readouterr().out
    assert status in (0, 1), printed
    if split == len(host_drains):
        assert status == 0, printed
    else:
        different_at = int(re.search(r"different at tick (\d+)", printed).group(1)) \
            if status else len(host_drains)
        assert different_at >= split, printed


def test_emulator_answers_replayed_commands_and_counts_malformed_ones(wire_run, tmp_path):
    r = wire_run
    run_cmds = commands(r.wire)
    answered_before = len(run_cmds)
    # canplayer replays the run's first commands. The emulator's alive-counter check follows
    # the last command it saw; start the window where the 4-bit counter (DBC: 0..14) continues
    # it, so every replayed command is the next in sequence.
    last_counter = decode(run_cmds[-1])["Counter"]
    start = next(i for i, m in enumerate(run_cmds) if decode(m)["Counter"] == (last_counter + 1) % 15)
    window = run_cmds[start:start + RATE_HZ]          # one second of commands
    play = tmp_path / "play.log"
    t0 = window[0].timestamp
    play.write_text("".join(f"({m.timestamp - t0 + 1:.6f}) {CHANNEL} 080#{bytes(m.data).hex().upper()}\n"
                            for m in window))
    base = receivers()
    listen = launch(["stdbuf", "-oL", "candump", "-L", f"{CHANNEL},180:7FF,190:7FF"],
                  tmp_path / "answers.log")
    wait_until(lambda: receivers() > base, 10, "candump listening")
    subprocess.run(["canplayer", "-I", str(play)], check=True, timeout=30)
    last_echo = decode(window[-1])["Tick"] % 256
    listen.wait_output(rf"^\(.*\) {CHANNEL} 190#....{last_echo:02X}", 10)
    # cansend: a HOST_CMD with a wrong DLC, one with a bad CRC (the last replayed command with
    # its CRC byte inverted), and a stranger; none may be answered
    bad_crc = bytearray(window[-1].data)
    bad_crc[0] ^= 0xFF
    for text in ("080#0102030405", f"080#{bad_crc.hex().upper()}", "123#DEADBEEF"):
        subprocess.run(["cansend", CHANNEL, text], check=True, timeout=10)
    time.sleep(1.0)
    listen.stop(grace=15)
    answers = list(can.LogReader(str(tmp_path / "answers.log")))
    for fid in (DRIVE_FB, LOAD_FB):
        echoes = [decode(m)["TickEcho"] for m in answers if m.arbitration_id == fid]
        # one answer per replayed command, carrying its tick; nothing after the last one
        assert echoes == [decode(m)["Tick"] % 256 for m in window], fid
    # the emulator's final counts line: every good command answered (the run's and the
    # replayed ones), the two malformed commands counted by class, the stranger never seen
    assert r.bench.stop(grace=15) == 0
    line = next(ln for ln in r.bench.output().splitlines() if ln.startswith("hil bench: stopped"))
    assert f"{answered_before + len(window):,} commands answered" in line, line
    rejected = ast.literal_eval(line.split("rejected frames: ", 1)[1])
    assert rejected == {"WRONG_DLC": 1, "BAD_CRC": 1}, line


def test_link_down_mid_run_ends_the_host_failed_with_its_recording_complete(
        files, spawn, link, tmp_path):
    bench = spawn(bench_argv(files), env=ENV)
    bench.wait_output(r"^hil bench: on ", 120)
    out = tmp_path / "run"
    host = spawn(run_argv(files, out), env=ENV)
    host.wait_output(r"^hil run: .* Hz", 120)
    # an independent witness of the commands on the wire until the link goes down
    seen = []
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": HOST_CMD, "can_mask": 0x7FF, "extended": False}]) as witness:
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            if (m := witness.recv(0.1)) is not None:
                seen.append(decode(m)["Tick"])
        link.set(False)
        t_down = time.time()
    status = host.wait(60)
    assert status == 1, host.output()
    lines = [ln for ln in host.output().splitlines() if ln.startswith("hil: ")]
    # one line saying why; ENETDOWN is what the kernel gives a socket on a link that went down
    # (net/can/raw.c, NETDEV_DOWN), "Network is down" its strerror
    assert len(lines) == 1 and "Network is down" in lines[0], host.output()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] and summary["final_mode"] in ("SAFE", "FAULT"), summary["final_mode"]
    log = list(can.LogReader(str(out / "frames.blf")))
    ticks = [decode(m)["Tick"] for m in commands(m for m in log if not m.is_rx)]
    # the recording is complete up to the moment: ticks without a gap from the first, every
    # command the witness saw on the wire among them, nothing recorded as sent after the drop
    assert ticks == list(range(len(ticks))) and len(ticks) > RATE_HZ
    assert set(seen) <= set(ticks) and seen
    assert max(m.timestamp for m in log if not m.is_rx) <= t_down + 0.05
