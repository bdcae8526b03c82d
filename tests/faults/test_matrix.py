"""The fault matrix (tools/fault_matrix.py): every case ends as DESIGN.md's rules say and the
recording holds every frame the host handled.

Expected outcomes, from DESIGN.md "Reception rules" and profiles/host.yaml: a frame with a bad
CRC, a repeated or a skipped counter is dropped, so n frames lost in a row leave n + 1 ticks
without a good frame (the one after a gap is dropped for its skipped counter); a controller is
lost when its last good frame is older than 3 ticks — a lost drive is a FAULT with ESTOP, a
lost load a trip (STOPPING → SAFE); a steadily delayed stream is as old as its delay; a drive
reporting FAULT, an over-speed beyond 1050 rpm, a TL request beyond the DC machine's rating for
more than 0.05 s trip; SIGINT/SIGTERM ramp down to SAFE; the bench's emulator, left without
commands for longer than its 20 ms watchdog, latches torque off. Each row's bound on the ticks
to react (``within``) is the rule's, with one tick of loop delay.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import can
import pytest

import fault_matrix as fm

ROOT = Path(__file__).resolve().parents[2]
LOCKSTEP = [c[0] for c in fm.lockstep_cases()]
REALTIME = ["SIGINT to the host", "SIGTERM to the host", "SIGINT twice to the host",
            "emulator killed (stops answering)", "interface down (send and receive fail)",
            "disk full under the recording (ENOSPC)", "host killed (emulator alone, command watchdog)"]


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("matrix")
    return {r.fault: r for r in fm.run_all(tmp)}


@pytest.mark.parametrize("fault", LOCKSTEP + REALTIME)
def test_each_fault_ends_as_designed(rows, fault):
    r = rows[fault]
    assert r.outcome == r.expect, f"{fault}: {r.reaction} → {r.final}"
    if r.within is not None:
        assert r.react_ticks is not None and r.react_ticks <= r.within, r
    if not r.expect_lost_ok:
        assert r.lost == 0, f"{fault}: {r.lost} frames missing from the recording"
    if fault.startswith("interface down"):
        # nothing reaches a bus that is down, ESTOP included: the bench's own command
        # watchdog is what stops it
        assert "watchdog tripped" in r.note
    elif r.expect == "FAULT" and "host killed" not in fault:
        assert r.estop, "a FAULT sends ESTOP"
    if r.expect == "recovered":
        assert not r.estop


def test_one_lost_frame_is_counted_not_tripped(rows):
    # the dropped frame itself never reaches the host; the next one's counter skips one value
    # and is rejected: exactly one SKIPPED_COUNTER
    assert rows["one DRIVE_FB dropped"].rejected == {"SKIPPED_COUNTER": 1}
    # 100 ticks of duplicates: every copy repeats its original's counter
    assert rows["every feedback frame duplicated, 100 ticks"].rejected["REPEATED_COUNTER"] == 200


def test_the_table_has_one_row_per_case(rows):
    text = fm.table(list(rows.values()))
    assert text.count("\n") == len(LOCKSTEP) + len(REALTIME) + 1
    assert "| NO " not in text


def _netns_works() -> str | None:
    probe = subprocess.run([str(ROOT / "tools" / "netns"), "run", "--", "true"],
                           capture_output=True, text=True)
    return None if probe.returncode == 0 else probe.stderr.strip() or "tools/netns failed"


def test_host_killed_with_sigkill_bench_zeroes_torque_and_the_log_is_readable(tmp_path):
    """Two processes on udp_multicast in a loopback-only namespace: kill -9 the host; the
    emulator latches torque off once its command watchdog runs out, and the host's recording is
    readable, short of at most one flush interval (profiles/host.yaml: 0.5 s = 500 ticks), and
    replays identical up to its last flushed frame with the manifest written before the first
    tick. The pair runs with the timeouts a busy machine needs (tests/faults/_two_process.py)."""
    from hil.replay.check import check
    why = _netns_works()
    if why:
        pytest.skip(f"no private network namespace here: {why}")
    done = subprocess.run([str(ROOT / "tools" / "netns"), "run", "--", sys.executable,
                           str(Path(__file__).with_name("_two_process.py")), str(tmp_path)],
                          capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    r = json.loads(done.stdout.strip().splitlines()[-1])
    watchdog_ticks = r["watchdog_ms"]       # at 1 kHz
    assert r["watchdog_trips"] == 1, r["bench_output"]
    # more than the watchdog's ticks without a command, checked once per bench loop: a few
    # ticks late on a loaded machine (a pair whose bench was held off longer is tried again)
    assert watchdog_ticks < r["watchdog_after_ticks"] <= watchdog_ticks + r["trip_late_ticks"], \
        r["bench_output"]
    assert r["logged_commands"] > 1000
    lost = r["bench_answered"] - r["logged_commands"]
    assert lost <= 500 + 2, r                             # + the commands in flight
    run = Path(r["run_dir"])
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["completed"] is False and "final_mode" not in manifest
    res = check(run / "frames.blf")
    assert res.identical and res.ticks == r["logged_commands"], "\n".join(res.lines())


@pytest.mark.parametrize("fault, why", [
    # the drive still sends, but what it sends cannot be (drivers/plausibility.py) ...
    ("shaft speed reading jumps 400 → 1100 rpm", "dropped (the last at tick"),
    ("bad CRC on every DRIVE_FB", "bad CRC"),
    # ... or it has stopped sending
    ("emulator stops answering (SILENT both)", "none arrived since"),
])
def test_a_lost_controller_says_whether_its_frames_stopped_or_were_dropped(rows, fault, why):
    assert "controller lost" in rows[fault].reason and why in rows[fault].reason
    if "jumps" in fault:
        assert rows[fault].reason.endswith("value the bench cannot report)")
