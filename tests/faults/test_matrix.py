"""The fault matrix (hil.lab.fault_matrix): every case's fault is injected, the host detects it
at the tick the rules give, and the case ends as the rules say with the recording holding every
frame the host handled — and without its fault, every row fails.

Expected outcomes, from docs/design/reception.md and profiles/host.yaml: a frame with a bad
CRC, a repeated or a skipped counter is dropped, so n frames lost in a row leave n + 1 ticks
without a good frame (the one after a gap is dropped for its skipped counter); a controller is
lost when its last good frame is older than 3 ticks — a lost drive is a FAULT with ESTOP, a
lost load a trip (STOPPING → SAFE); a steadily delayed stream is as old as its delay; a drive
reporting FAULT, an over-speed beyond 1050 rpm, a TL request beyond the DC machine's rating for
more than 0.05 s trip; an open phase the scenario did not open is reported; SIGINT/SIGTERM ramp
down to SAFE; the bench's emulator, left without commands for longer than its 20 ms watchdog,
latches torque off. Each row's bound on the ticks to react (``within``) is the rule's, with one
tick of loop delay.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from enps_drivers.faults import FeedbackFaults
from hil.lab import fault_matrix as fm

ROOT = Path(__file__).resolve().parents[2]
LOCKSTEP = [c.fault for c in fm.lockstep_cases()]
REALTIME = ["SIGINT to the host", "SIGTERM to the host", "SIGINT twice to the host",
            "emulator killed (stops answering)", "interface down (send and receive fail)",
            "disk full under the recording (ENOSPC)", "host killed (emulator alone, command watchdog)"]


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("matrix")
    return {r.fault: r for r in fm.run_all(tmp)}


@pytest.mark.parametrize("fault", LOCKSTEP + REALTIME)
def test_each_fault_is_injected_detected_and_ends_as_designed(rows, fault):
    r = rows[fault]
    assert r.injected > 0, f"{fault}: nothing injected"
    assert r.sign.met(r.detected), f"{fault}: {r.sign} expected, seen at {r.detected}"
    assert r.outcome == r.expect, f"{fault}: {r.reaction} → {r.final}"
    if r.within is not None:
        assert r.react_ticks is not None and r.react_ticks <= r.within, r
    if not r.expect_lost_ok:
        assert r.lost == 0, f"{fault}: {r.lost} frames missing from the recording"
    assert r.ok, r.problems
    if fault.startswith("interface down"):
        # nothing reaches a bus that is down, ESTOP included: the bench's own command
        # watchdog is what stops it
        assert "watchdog tripped" in r.note
    elif r.expect == "FAULT" and "host killed" not in fault:
        assert r.estop, "a FAULT sends ESTOP"
    if r.expect in ("recovered", "reported"):
        assert not r.estop


def test_every_row_fails_without_its_fault(tmp_path):
    """The self-check of the checks: the same cases with the injection switched off. Each row
    must fail, on its injection check and on its detection check each."""
    rows = fm.run_all(tmp_path, inject=False)
    assert [r.fault for r in rows] == LOCKSTEP + REALTIME
    for r in rows:
        assert not r.ok, f"{r.fault} passes without its fault"
        assert r.injected == 0 and not r.sign.met(r.detected), r


def test_every_comm_fault_row_fails_with_a_broken_injector(tmp_path, monkeypatch):
    """An injector that arms its faults but lets every frame through unchanged: the rows whose
    fault goes through it fail, whatever the injector counts for itself."""
    monkeypatch.setattr(FeedbackFaults, "process", lambda self, frames, tick: list(frames))
    through_injector = [f for f in LOCKSTEP if any(w in f for w in (
        "delayed", "CRC", "REPEAT_COUNTER", "STALE", "restart", "SILENT"))]
    assert len(through_injector) == 12
    rows = fm.run_all(tmp_path, fast=True)
    for r in rows:
        assert r.ok != (r.fault in through_injector), (r.fault, r.problems)


def test_an_empty_selection_is_an_error(capsys):
    assert fm.main(["--fast", "--only", "nosuchcase"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "'nosuchcase'" in err


def test_one_lost_frame_is_counted_not_tripped(rows):
    # the dropped frame itself never reaches the host; the next one's counter skips one value
    # and is rejected: exactly one SKIPPED_COUNTER
    assert rows["one DRIVE_FB dropped"].rejected == {"SKIPPED_COUNTER": 1}
    # 100 ticks of duplicates: every copy repeats its original's counter
    assert rows["every feedback frame duplicated, 100 ticks"].rejected["REPEATED_COUNTER"] == 200
    assert rows["every feedback frame duplicated, 100 ticks"].injected == 200


def test_the_table_has_one_row_per_case(rows):
    text = fm.table(list(rows.values()))
    assert text.count("\n") == len(LOCKSTEP) + len(REALTIME) + 1
    assert "NO:" not in text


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
    assert check(run / "frames.blf").status == 3         # never completed: not the whole run
    res = check(run / "frames.blf", allow_partial=True)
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
