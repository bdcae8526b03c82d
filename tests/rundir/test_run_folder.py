"""A run directory is one run (hil.rundir, hil.manifest): a dated folder per run with
``runs/latest`` pointing at the newest, ``--overwrite`` leaving nothing of the earlier run, and a
run killed outright leaving a manifest and frames that replay identical up to the last flush."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import can
import yaml

from enps_drivers.dbc import load_protocol
from hil.cli import main
from hil.replay.check import check

ROOT = Path(__file__).resolve().parents[2]
HOST_CMD = load_protocol().frame("HOST_CMD").frame_id
SIL = ["sil", "--mechanical", "--no-figures", "--duration", "1"]


def utc_stamp(text: str) -> datetime:
    return datetime.strptime(text, "%Y%m%dT%H%M%SZ").replace(tzinfo=timezone.utc)


def test_each_run_gets_a_dated_folder_and_runs_latest_follows(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = datetime.now(timezone.utc).replace(microsecond=0)
    assert main(SIL) == 0
    assert main(SIL + ["--trace"]) == 0
    after = datetime.now(timezone.utc)
    runs = tmp_path / "runs"
    folders = sorted(p for p in runs.iterdir() if not p.is_symlink())
    assert len(folders) == 2
    for p in folders:
        stamp, rest = p.name.split("-", 1)
        assert before <= utc_stamp(stamp) <= after
        # <command>-<cycle>, and a suffix only for a second run in the same second
        assert re.fullmatch(r"sil-maneuver_120s(-2)?", rest), p.name
        assert json.loads((p / "manifest.json").read_text())["completed"] is True
    first, second = folders                 # by name: by time, then the suffix
    # latest is a relative symlink to the newest run; the earlier run is left as it was
    latest = runs / "latest"
    assert latest.is_symlink() and os.readlink(latest) == second.name
    assert (latest / "frames.blf").is_file() and not (first / "frames.blf").exists()
    assert [p.name for p in runs.iterdir() if p.name.startswith(".")] == []   # no temporary link


def test_two_runs_in_one_second_get_two_folders(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    frozen = time.gmtime()
    monkeypatch.setattr("hil.rundir.time.gmtime", lambda *a: frozen)
    assert main(SIL) == 0 and main(SIL) == 0
    stamp = time.strftime("%Y%m%dT%H%M%SZ", frozen)
    names = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert names == [f"{stamp}-sil-maneuver_120s", f"{stamp}-sil-maneuver_120s-2", "latest"]
    assert os.readlink(tmp_path / "runs" / "latest") == f"{stamp}-sil-maneuver_120s-2"


def test_overwrite_leaves_nothing_of_the_earlier_run(tmp_path):
    out = tmp_path / "run"
    outside = tmp_path / "keep.json"
    outside.write_text("not the run's")
    # an earlier run with a trace and figures, and a link in it to a file outside
    assert main(["sil", "--mechanical", "--duration", "1", "--trace", "--out", str(out)]) == 0
    old = {p.name for p in out.iterdir()}
    assert {"frames.blf", "report.html"} <= old and any(n.endswith(".png") for n in old)
    (out / "summary.json").unlink()
    (out / "summary.json").symlink_to(outside)
    assert main(SIL + ["--out", str(out)]) == 2             # refused without --overwrite
    assert {p.name for p in out.iterdir()} == old
    assert main(SIL + ["--out", str(out), "--overwrite"]) == 0
    # only what this run writes: no frames or figures of the earlier one beside its manifest
    assert {p.name for p in out.iterdir()} == {"manifest.json", "signals.csv", "summary.json"}
    assert outside.read_text() == "not the run's"           # a link went, not its target
    assert json.loads((out / "manifest.json").read_text())["frames_file"] is None


def test_a_run_killed_outright_replays_identical_up_to_its_last_flushed_frame(tmp_path):
    """``hil demo`` (host and emulator in one process on python-can's virtual bus) killed with
    SIGKILL: the manifest written before the first tick says the run did not complete, and the
    frames, flushed every profiles/host.yaml flush_interval_s, end on a flushed tick that the
    replay reaches without a difference."""
    host = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    flush_ticks = round(host["record"]["flush_interval_s"] * host["rate_hz"])
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "hil", "demo", "--no-rt", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT)
    timing = out / "timing.csv"
    try:
        end = time.monotonic() + 120
        while not (timing.exists() and timing.read_bytes().count(b"\n") > 2 * flush_ticks):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < end, "the demo never flushed two intervals"
            time.sleep(0.02)
        time.sleep(0.2)                    # between two flushes
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["completed"] is False and manifest["command"] == "demo"
    assert "final_mode" not in manifest and manifest["frames_file"] == "frames.blf"
    frames = list(can.LogReader(str(out / "frames.blf")))   # python-can reads the killed file
    commands = sum(1 for m in frames if m.arbitration_id == HOST_CMD and not m.is_rx)
    # at least what the flushes made durable; BLF containers written between flushes (16 kB
    # each) may add more, and the last of them may end inside a tick
    assert commands >= 2 * flush_ticks
    # the run never ended: its trace is not the whole run (exit 3) unless the part is asked for
    assert check(out / "frames.blf").status == 3
    res = check(out / "frames.blf", allow_partial=True)
    assert res.identical and res.status == 0 and res.ticks == commands, "\n".join(res.lines())
    # every frame the host sent is compared but those of a tick the kill cut (its command
    # recorded, its receipt not)
    sent = sum(1 for m in frames if not m.is_rx)
    assert sent - 2 <= res.compared <= sent
