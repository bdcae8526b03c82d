"""Bad inputs around checkpoints: ``hil sil/run --checkpoint-every``, ``hil replay check
--from/--workers`` and several runs; each one line naming what is wrong and exit 2."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hil.cli import main

RAMP = "description: bad-input ramp\npoints: [[0, 0], [0.1, 0], [0.4, 300], [1, 300]]\n"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cp_bad")
    (d / "ramp.yaml").write_text(RAMP)
    assert main(["sil", "--cycle", str(d / "ramp.yaml"), "--mechanical", "--trace",
                 "--duration", "0.4", "--checkpoint-every", "0.1", "--out", str(d / "run"),
                 "--no-figures"]) == 0
    return d / "run"


@pytest.fixture
def run(recorded, tmp_path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(recorded, dst)
    return dst


@pytest.mark.parametrize("value", ["-1", "nan", "1e9", "soon"])
def test_sil_checkpoint_interval_out_of_range(fails, value):
    fails(["sil", "--mechanical", "--checkpoint-every", value], "--checkpoint-every")


def test_from_a_run_without_checkpoints(fails, run):
    (run / "checkpoints.jsonl").unlink()
    m = json.loads((run / "manifest.json").read_text())
    del m["checkpoints"]
    (run / "manifest.json").write_text(json.dumps(m))
    fails(["replay", "check", run, "--from", "0.2"], "--from", "no checkpoints")


def test_from_with_a_profile_override(fails, run):
    fails(["replay", "check", run, "--from", "0.2", "--host", "host"], "--from", "recorded")


def test_from_with_workers(fails, run):
    fails(["replay", "check", run, "--from", "0.2", "--workers", "2"], "--from", "--workers")


@pytest.mark.parametrize("value", ["0", "-2", "1.5", "1000"])
def test_workers_out_of_range(fails, run, value):
    fails(["replay", "check", run, "--workers", value], "--workers")


def test_from_negative(fails, run):
    fails(["replay", "check", run, "--from", "-1"], "--from")


def test_manifest_with_several_runs(fails, run, recorded):
    fails(["replay", "check", run, recorded, "--manifest", run / "manifest.json"],
          "--manifest", "one run")


def test_a_checkpoint_file_that_is_not_one(fails, run):
    (run / "checkpoints.jsonl").write_text('{"schema": 99}\n{"schema": 99}\n')
    fails(["replay", "check", run, "--from", "0.2"], "checkpoints.jsonl", "line 1", "schema")


def test_a_run_folder_without_a_trace(fails, tmp_path):
    (tmp_path / "nothing").mkdir()
    fails(["replay", "check", tmp_path / "nothing"], "manifest")
