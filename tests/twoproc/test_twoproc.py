"""``hil bench`` and ``hil run`` as two processes at 1 kHz on python-can's udp_multicast bus, in
a private loopback-only network namespace (tools/netns), through hil.lab.twoproc: a short run,
the emulator killed mid-run, Ctrl-C on the host once and twice (the two-process targets of
docs/design/architecture.md); each run's recording replays bit for bit (``replay check``),
however the run ended.

The expectations are the protocol's and the supervisor's rules (docs/design/): one HOST_CMD per
tick, each answered by one DRIVE_FB and one LOAD_FB, DRIVE_FB2 every 10th tick; a controller
whose last good frame is older than its timeout is lost and the host goes to its safe state;
the bench must never be left with a torque command. The frame figures come from the host's
frame log read with cantools and the DBC, not from the host's own counters.

These runs share the machine with whatever else runs, and this VM's stalls of several ms (up
to 32 ms under SCHED_FIFO, measured) make the shipped 3-tick (3 ms) timeout and 20 ms emulator
watchdog fail a run now and then for reasons not under test. The runs here allow 50 ticks and
give the emulator a 200 ms watchdog (hil/lab/twoproc.py measures the shipped settings).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import can
import cantools
import pytest

from enps_drivers.dbc import load_protocol

ROOT = Path(__file__).resolve().parents[2]
NETNS = ROOT / "tools" / "netns"
TWOPROC = ["-m", "hil.lab.twoproc"]
RATE_HZ = 1000                         # profiles/host.yaml, the shipped rate
PROTOCOL = load_protocol()
HOST_CMD, DRIVE_FB, LOAD_FB = (PROTOCOL.frame(n).frame_id for n in ("HOST_CMD", "DRIVE_FB", "LOAD_FB"))
LINK_TIMEOUT_TICKS = 50
TOLERANT = ["--link-timeout-ticks", str(LINK_TIMEOUT_TICKS), "--watchdog-ms", "200"]

pytestmark = pytest.mark.slow


def _netns_missing() -> str | None:
    if os.geteuid() != 0:
        return "needs root (unshare --net for tools/netns)"
    if not shutil.which("unshare"):
        return "needs unshare (util-linux)"
    try:
        import msgpack  # noqa: F401  python-can's udp_multicast packs frames with it
    except ImportError:
        return "needs msgpack for python-can's udp_multicast"
    done = subprocess.run([str(NETNS), "run", "--", "true"], capture_output=True, text=True)
    if done.returncode:
        return f"tools/netns does not work here: {done.stderr.strip()}"
    return None


@pytest.fixture(scope="module")
def netns():
    missing = _netns_missing()
    if missing:
        pytest.skip(missing)


def twoproc(tmp_path: Path, *args: str) -> dict:
    """Run hil/lab/twoproc.py in a fresh namespace; its figures (the --json file)."""
    out, figures = tmp_path / "twoproc", tmp_path / "twoproc.json"
    done = subprocess.run([str(NETNS), "run", "--", sys.executable, *TWOPROC, "--no-sil",
                           "--mechanical", "--out", str(out), "--json", str(figures), *args],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert figures.exists(), done.stdout + done.stderr
    r = json.loads(figures.read_text())
    r["stdout"], r["out"] = done.stdout, out
    return r


def replays_identical(r: dict) -> None:
    """The run's frames, replayed with its manifest's tick inputs: every frame recomputed."""
    from hil.replay.check import check
    res = check(r["out"] / "run" / "frames.blf")
    assert res.identical, "\n".join(res.lines())
    assert res.ticks == r["summary"]["ticks"] + 1          # and the final command's tick


def bench_count(line: str, what: str) -> int:
    return int(re.search(rf"{what} (\d+)", line).group(1))


def bench_answered(line: str) -> int:
    """The commands the emulator says it answered (its final line)."""
    return int(re.search(r"([\d,]+) commands answered", line).group(1).replace(",", ""))


def answered_last(frames: Path) -> float:
    """When the host sent the command that the last feedback it drained answers (its TickEcho,
    the command's Tick modulo 256, resolved to the newest such command then sent)."""
    db = cantools.database.load_file(str(ROOT / "drivers" / "bench.dbc"))
    sent, n, last = {}, -1, None
    for m in can.LogReader(str(frames)):
        if not m.is_rx and m.arbitration_id == HOST_CMD:
            n += 1
            sent[n] = m.timestamp
        elif m.is_rx and m.arbitration_id in (DRIVE_FB, LOAD_FB):
            echo = db.decode_message(m.arbitration_id, bytes(m.data))["TickEcho"]
            last = n - ((n - echo) % 256)
    return sent[last]


def starved(r: dict) -> bool:
    """The VM took the CPUs away, and the run measured the machine, not the programs: more than
    5 % of the deadlines missed under SCHED_FIFO (seen once in a CI run: 2,141 missed in 6,540
    ticks, wake-up p99 3.7 ms, answers 11 ticks late), or an answer drained later than the link
    timeout the run was given, for which the host rightly takes its controller for lost (seen
    with both cores busy and other work on the machine: 69 ticks late, or never before the
    host gave up)."""
    s, log = r["summary"], r["log"]
    if s.get("scheduler", {}).get("missed_deadlines", 0) > 0.05 * max(1, s.get("ticks", 0)):
        return True
    if log.get("max_delay_ticks", 0) > LINK_TIMEOUT_TICKS:
        return True
    # a controller lost, though the emulator was alive and answered every command the host
    # sent: its answers came later than the timeout (none did in the end)
    return "controller lost" in str(s.get("reason")) and r["bench_exit"] != -9 and \
        bool(r["bench_line"]) and bench_answered(r["bench_line"]) == log.get("commands")


def unstarved(tmp_path: Path, *args: str) -> dict:
    """twoproc with a fresh pair when the machine, not the run, failed (3 attempts)."""
    for attempt in range(3):
        r = twoproc(tmp_path / f"try{attempt}", *args, *TOLERANT)
        if not starved(r):
            return r
    pytest.fail(f"the machine starved all 3 attempts:\n{r['stdout']}")


def test_a_short_run_at_1_khz_loses_no_frame_and_completes(netns, tmp_path):
    duration = 6.0
    r = unstarved(tmp_path, "--duration", f"{duration:g}")
    s, log = r["summary"], r["log"]
    assert r["host_exit"] == 0 and s["final_mode"] == "SAFE" and s["reason"] == "cycle complete", \
        r["stdout"]
    assert s["ticks"] >= duration * RATE_HZ
    # every tick's command in the log, in order, one more for the final disabled command
    assert log["commands"] == s["ticks"] + 1 and log["ticks_in_order"]
    # no frame lost: every command reached the emulator, and every one up to the last the host
    # drained an answer to was answered by both controllers; DRIVE_FB2 with every 10th command
    assert bench_answered(r["bench_line"]) == log["commands"], r["bench_line"]
    assert log["lost"] == 0, r["stdout"]
    assert abs(log["drive_fb2"] - log["answerable"] / 10) <= 2
    # no bad frame on either side
    assert set(s["frame_counts"]) == {"GOOD"}, s["frame_counts"]
    assert r["bench_line"].endswith("rejected frames: none"), r["bench_line"]
    assert set(log["rx_ids"]) == {PROTOCOL.frame(n).frame_id for n in ("DRIVE_FB", "DRIVE_FB2", "LOAD_FB")}


def test_killing_the_emulator_is_detected_within_the_timeout_with_the_recording_complete(
        netns, tmp_path):
    timeout = LINK_TIMEOUT_TICKS
    r = unstarved(tmp_path, "--duration", "8", "--kill-bench-after", "3")
    s, log = r["summary"], r["log"]
    assert r["bench_exit"] == -9                      # SIGKILL: it said nothing more
    # non-zero exit and one line saying why
    assert r["host_exit"] == 1
    assert len(r["host_stderr"]) == 1 and re.match(
        r"hil: run ended FAULT: (drive|load) controller lost", r["host_stderr"][0]), r["host_stderr"]
    assert s["failed"] and s["final_mode"] == "FAULT"
    # nothing came from the dead process: the last answer the host drained answers a command
    # sent before the kill (however late a busy machine delivered it), and the ESTOP came after
    assert answered_last(r["out"] / "run" / "frames.blf") < r["event_time"] < log["estop_time"]
    # lost when the last good frame is older than the timeout: the first tick after the
    # last drain at which its age exceeds the timeout (one tick sooner for a controller that
    # answered once less before dying)
    assert timeout <= log["estop_tick"] - log["last_rx_tick"] <= timeout + 1, log
    # the recording is complete up to that moment: every tick's command, the ESTOP last
    assert log["commands"] == s["ticks"] + 1 and log["ticks_in_order"] and log["estop_last"]
    timing = (r["out"] / "run" / "timing.csv").read_text().splitlines()
    assert len(timing) == 1 + s["ticks"]
    replays_identical(r)


def test_ctrl_c_on_the_host_stops_it_safe_and_the_emulator_zeroes_its_torque(netns, tmp_path):
    r = unstarved(tmp_path, "--duration", "8", "--interrupt-host-after", "5")
    s, log = r["summary"], r["log"]
    # an operator's stop is not a failure: SAFE, exit 0, said on stdout
    assert r["host_exit"] == 0 and s["final_mode"] == "SAFE" and not s["failed"], \
        f"{s['final_mode']}: {s['reason']}\n{r['stdout']}"
    assert s["reason"] == "SIGINT" and r["host_final"] == "hil run: ended SAFE: SIGINT"
    assert s["ticks"] < 8 * RATE_HZ
    assert log["commands"] == s["ticks"] + 1 and log["ticks_in_order"] and log["lost"] == 0
    assert bench_answered(r["bench_line"]) == log["commands"], r["bench_line"]
    # the emulator's last answers, to the host's disabled commands: drive not running, no
    # torque from either machine
    assert log["last_drive_state"] == "READY"
    assert log["last_motor_torque_Nm"] == 0.0 and log["last_load_torque_Nm"] == 0.0
    # then the commands stopped: its watchdog latched torque off (no ESTOP: nothing failed)
    line = r["bench_line"]
    assert bench_count(line, "watchdog") == 1 and bench_count(line, "ESTOP") == 0, line
    assert any("no HOST_CMD for" in x and "torque off" in x for x in r["bench_log"]), r["bench_log"]
    replays_identical(r)


def test_ctrl_c_twice_on_the_host_disables_at_once_and_the_run_replays(netns, tmp_path):
    # 5 s into maneuver_120s the 600 rpm/s ramp of profiles/host.yaml takes ~0.1 s more than
    # the second signal's 50 ms; the escalation ends it: SAFE, not a failure
    r = twoproc(tmp_path, "--duration", "8", "--interrupt-host-after", "5",
                "--interrupt-again-after", "0.05", *TOLERANT)
    s = r["summary"]
    assert r["host_exit"] == 0 and s["final_mode"] == "SAFE" and not s["failed"], r["stdout"]
    moves = [(t, text) for t, text in s["host_events"] if "→" in text or "requested" in text]
    stop, again = (t for t, text in moves if text.startswith("stop requested"))
    assert moves[-4:] == [(stop, "stop requested: SIGINT"), (stop, "RUN → STOPPING: SIGINT"),
                          (again, "stop requested: SIGINT (again): stop at once"),
                          (again, "STOPPING → SAFE: SIGINT")], moves
    replays_identical(r)
