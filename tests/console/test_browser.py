"""A real headless Chromium (Playwright, the system's browser) against the console of an
emulated run: ``hil bench`` and ``hil run --inject --console`` as two processes on python-can's
udp_multicast bus in a private network namespace, driven by tests/console/drive.py.

What is expected comes from outside the console: the drive's own OpenPhaseMask (bit 0 is
phase 1, drivers/bench.dbc), the ESTOP Reason's value table in the DBC, the throttle's target
against the cycle's reference, the manifest's records and ``hil replay check``'s exit code.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

ROOT = Path(__file__).resolve().parents[2]
NETNS = ROOT / "tools" / "netns"
DBC = cantools.database.load_file(str(ROOT / "drivers" / "bench.dbc"))

THROTTLE_RPM = 100                     # drive.py's target, once the cycle asks 250 rpm and more
pytestmark = pytest.mark.slow


def _missing() -> str | None:
    if not Path("/usr/bin/chromium").exists():
        return "no chromium at /usr/bin/chromium (apt-get install chromium)"
    try:
        import aiohttp  # noqa: F401
        import playwright  # noqa: F401
    except ImportError as exc:
        return f"needs the console and test extras ({exc.name})"
    if os.geteuid() != 0 or not shutil.which("unshare"):
        return "needs root and unshare for tools/netns"
    return None


@pytest.fixture(scope="module")
def seen(tmp_path_factory):
    missing = _missing()
    if missing:
        pytest.skip(missing)
    out = tmp_path_factory.mktemp("console")
    done = subprocess.run([str(NETNS), "run", "--", sys.executable, str(ROOT / "tests" / "console" / "drive.py"),
                           "--out", str(out), "--json", str(out / "seen.json")],
                          capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert (out / "seen.json").exists(), done.stdout + done.stderr
    r = json.loads((out / "seen.json").read_text())
    assert "error" not in r, r
    return r


def test_the_speed_trace_updates(seen):
    (n0, tick0, _), (n1, tick1, _) = seen["seen"]["trace"]
    # 2 s apart: tens of snapshots at the console's 25 Hz, the host's ticks moved on
    assert n1 - n0 >= 10 and tick1 > tick0


def test_open_phase_1_shows_in_the_drive_feedback_and_in_the_recording(seen):
    assert seen["seen"]["open_mask"] == 1          # OpenPhaseMask bit 0: phase 1
    assert {"kind": "phase", "name": "open", "value": 1.0} in [
        {k: r.get(k) for k in ("kind", "name", "value")} for r in seen["manifest_inputs"]]
    assert any("open-phase mask 00001" in text for _, text in seen["summary"]["host_events"])


def test_the_throttle_moves_the_shaft_away_from_the_cycle(seen):
    t = seen["seen"]["throttle"]
    assert abs(t["omega_rpm"] - THROTTLE_RPM) < 25 and t["cycle_ref_rpm"] - THROTTLE_RPM > 100


def test_a_watchers_control_is_refused_with_its_reason(seen):
    assert seen["seen"]["watcher_role"] is False
    op, why = seen["seen"]["watcher_refused"]
    assert op == "throttle" and "watching" in why


def test_estop_goes_on_the_bus_and_the_run_ends_safe(seen):
    assert seen["seen"]["estop_socket_open"]      # the page's own socket to the ESTOP sender
    frames = seen["seen"]["estop_frames"]
    # two: the console's ESTOP sender's, then the host's at the tick it took the ESTOP
    assert len(frames) == 2, frames
    estop = DBC.get_message_by_name("ESTOP")
    assert str(estop.decode(bytes.fromhex(frames[0][1]))["Reason"]) == "OPERATOR"
    s = seen["summary"]
    assert s["final_mode"] == "SAFE" and not s["failed"], (s["final_mode"], s["reason"])
    assert seen["host_exit"] == 0


def test_replay_check_of_that_run_is_identical(seen):
    kinds = {r["kind"] for r in seen["manifest_inputs"]}
    assert {"phase", "throttle", "mark", "estop"} <= kinds
    assert seen["replay"]["code"] == 0, seen["replay"]["out"]
    assert "identical" in seen["replay"]["out"]
