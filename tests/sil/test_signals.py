"""``hil sil`` stopped by SIGINT or SIGTERM ends as ``hil run`` does (hil.host.runtime): the host
ramps down to SAFE, an operator's stop is not a failure (exit 0), and the run directory holds
everything the run computed — frames closed with their header, signals.csv, summary.json and a
completed manifest saying which signal stopped it, from which the trace replays identical."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from enps_drivers.dbc import load_protocol
from hil.replay.check import check

ROOT = Path(__file__).resolve().parents[2]
HOST_CMD = load_protocol().frame("HOST_CMD").frame_id
# a few 16 kB frame containers (hil.record) in the file: some 400 ticks, past RUN at tick 151
WELL_INTO_RUN_BYTES = 20_000
FULL_CYCLE_TICKS = 120 * 1000      # maneuver_120s at profiles/host.yaml's 1 kHz


def wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_a_signal_ramps_sil_down_to_safe_and_every_file_is_written(tmp_path, sig):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "hil", "sil", "--mechanical", "--trace",
                             "--no-figures", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    frames = out / "frames.blf"
    try:
        wait_for(lambda: frames.exists() and frames.stat().st_size > WELL_INTO_RUN_BYTES or
                 proc.poll() is not None, 120, "the run's first frames")
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    name = sig.name
    assert proc.returncode == 0 and stderr == "", stderr
    assert f"ended SAFE: {name}" in stdout, stdout
    assert {p.name for p in out.iterdir()} == {"frames.blf", "signals.csv", "summary.json",
                                               "manifest.json"}
    manifest = json.loads((out / "manifest.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert manifest["completed"] is True and manifest["interrupted"] == name
    assert manifest["final_mode"] == "SAFE" and manifest["reason"] == name
    assert summary["interrupted"] == name and not summary["failed"]
    assert summary["comparison"]["speed_max_diff_pct_rated"] is not None
    ticks = manifest["ticks"]
    assert 0 < ticks < FULL_CYCLE_TICKS
    # the ramp: the stop request, then STOPPING, then SAFE, and nothing else
    events = [text for _, text in manifest["events"]]
    stop = events.index(f"stop requested: {name}")
    assert events[stop:] == [f"stop requested: {name}", f"RUN → STOPPING: {name}",
                             f"STOPPING → SAFE: {name}"], events
    # the frame log was closed: its header counts every frame in it, one command per tick
    reader = can.BLFReader(str(frames))
    logged = list(reader)
    assert reader.object_count == len(logged) > 0
    assert sum(1 for m in logged if m.arbitration_id == HOST_CMD and not m.is_rx) == ticks
    assert (out / "signals.csv").read_text().count("\n") > 1
    # and it replays: the stop request is fed back at the tick the host consumed it
    res = check(frames)
    assert res.identical and res.ticks == ticks, "\n".join(res.lines())
