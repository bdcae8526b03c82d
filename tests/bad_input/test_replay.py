"""Bad inputs to ``hil replay check|play|live|export``: a file, a folder or a manifest that is
wrong, each one line naming it and exit 2. The traces and manifests are a real short run's
(``hil sil --trace``), edited by the row."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import can
import pytest

from hil.cli import main

RAMP = "description: bad-input ramp\npoints: [[0, 0], [0.1, 0], [0.4, 300], [1, 300]]\n"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("replay_bad")
    (d / "ramp.yaml").write_text(RAMP)
    code = main(["sil", "--cycle", str(d / "ramp.yaml"), "--mechanical", "--trace",
                 "--duration", "0.4", "--out", str(d / "run"), "--no-figures"])
    assert code == 0
    return d / "run"


@pytest.fixture
def run(recorded, tmp_path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(recorded, dst)
    return dst


def edited_manifest(run: Path, edit) -> Path:
    m = json.loads((run / "manifest.json").read_text())
    edit(m)
    path = run.parent / "edited.json"
    path.write_text(json.dumps(m))
    return path


def nan_trace(run: Path) -> Path:
    """The run's frames as a candump log, one timestamp in the middle not a number."""
    msgs = list(can.LogReader(str(run / "frames.blf")))
    msgs[len(msgs) // 2].timestamp = math.nan
    path = run.parent / "nan.log"
    with can.Logger(str(path)) as log:
        for m in msgs:
            log.on_message_received(m)
    return path


def read_only_folder(tmp_path: Path) -> Path:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    # root writes into a mode-555 folder; no process creates files directly in /sys
    return ro if not os.access(ro, os.W_OK) else Path("/sys")


def test_export_into_a_missing_folder(fails, run, tmp_path):
    fails(["replay", "export", run / "frames.blf", "--to", tmp_path / "nowhere" / "x.csv"],
          "nowhere", "no folder")


@pytest.mark.parametrize("suffix", [".csv", ".mf4"])
def test_export_into_a_read_only_folder(fails, run, tmp_path, suffix):
    ro = read_only_folder(tmp_path)
    fails(["replay", "export", run / "frames.blf", "--to", ro / f"x{suffix}"],
          str(ro / f"x{suffix}"), "cannot write")


def test_export_onto_a_folder(fails, run, tmp_path):
    (tmp_path / "frames.csv").mkdir()
    fails(["replay", "export", run / "frames.blf", "--to", tmp_path / "frames.csv"],
          "frames.csv", "cannot write")


def test_export_onto_the_trace_itself(fails, run):
    csv = run / "frames.csv"
    assert main(["replay", "export", str(run / "frames.blf"), "--to", str(csv)]) == 0
    before = csv.read_bytes()
    fails(["replay", "export", csv, "--to", csv], "frames.csv", "overwritten")
    assert csv.read_bytes() == before


@pytest.mark.parametrize("edit, words", [
    (lambda m: m.update(options=[1, 2]), ("options", "mapping")),
    (lambda m: m.update(options="fast"), ("options", "mapping")),
    (lambda m: m["options"].update(estimator="kalman"), ("options.estimator", "kalman")),
    (lambda m: m["options"].update(duration=-1), ("options.duration", "-1")),
    (lambda m: m["options"].update(mechanical="yes"), ("options.mechanical", "yes")),
    (lambda m: m.update(versions=["1.0"]), ("versions", "mapping")),
    (lambda m: m.update(events={"0": "INIT"}), ("events", "list")),
    (lambda m: m.update(events=[["x", "stop requested: operator"]]), ("events", "[tick, text]")),
    (lambda m: m["sources"]["ship"].update(text="hull: {mass: many}\n"), ("sources.ship",)),
    (lambda m: m.update(trace={"file": "frames.blf", "frames": "many"}), ("trace", "frames")),
    (lambda m: m.update(completed="yes"), ("completed", "yes")),
], ids=["options list", "options text", "estimator kalman", "negative duration",
        "mechanical text", "versions list", "events mapping", "stop tick text",
        "ship profile text", "trace record", "complete text"])
@pytest.mark.parametrize("verb", ["check", "live"])
def test_a_bad_manifest(fails, run, edit, words, verb):
    fails(["replay", verb, run / "frames.blf", "--manifest", edited_manifest(run, edit)],
          "edited.json", *words)


def test_a_nan_timestamp_in_play(fails, run):
    fails(["replay", "play", nan_trace(run), "--bus", "virtual:replay_bad"],
          "nan.log", "timestamp nan", "sent the")


def test_a_nan_timestamp_in_export(fails, run, tmp_path):
    fails(["replay", "export", nan_trace(run), "--to", tmp_path / "x.csv"],
          "nan.log", "timestamp nan", "x.csv holds")


def test_a_nan_timestamp_in_live(fails, run):
    fails(["replay", "live", nan_trace(run), "--manifest", run / "manifest.json"],
          "nan.log", "timestamp nan")


def test_a_truncated_trace_in_play(fails, run):
    whole = (run / "frames.blf").read_bytes()
    (run / "frames.blf").write_bytes(whole[:len(whole) // 2])
    readable = sum(1 for _ in can.LogReader(str(run / "frames.blf")))
    # played once, not three times: what is there, and a line saying it was not the whole trace
    fails(["replay", "play", run / "frames.blf", "--bus", "virtual:replay_bad", "--loop", "3",
           "--speed", "50"], "frames.blf", "cut short", f"sent the {readable:,} frames")
