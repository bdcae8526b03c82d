"""``hil sil`` with the CiA 402 load, a phase fault on the drive, to SAFE; ``hil replay check``
gives back every frame the host sent, bit for bit, from the run's manifest (its mapping and EDS
texts included) — and says so no more once the host's CiA 402 side computes otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from hil.cli import main as hil_main

MAPPING = Path(__file__).resolve().parents[2] / "drivers" / "cia402_mapping.yaml"

pytestmark = pytest.mark.slow

CYCLE = {"description": "500 rpm in 3 s, hold", "points": [[0, 0], [1, 0], [4, 500], [8, 500]]}
SCENARIO = {"description": "phase 1 opens, then the drive reconfigures",
            "events": [{"t": 5.0, "open_phases": [1]}, {"t": 6.0, "reconfigure": True}]}


@pytest.fixture(scope="module")
def sil_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("sil")
    (d / "short.yaml").write_text(yaml.safe_dump(CYCLE))
    (d / "fault.yaml").write_text(yaml.safe_dump(SCENARIO))
    out = d / "run"
    status = hil_main(["sil", "--mapping", str(MAPPING), "--cycle", str(d / "short.yaml"),
                       "--scenario", str(d / "fault.yaml"), "--mechanical", "--trace",
                       "--no-figures", "--out", str(out)])
    return status, out


def test_sil_with_the_cia402_load_ends_safe_through_the_phase_fault(sil_run):
    status, out = sil_run
    summary = json.loads((out / "summary.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    assert status == 0 and summary["final_mode"] == "SAFE" and not summary["failed"]
    assert set(summary["frame_counts"]) == {"GOOD"}, summary["frame_counts"]
    assert {"mapping", "dbc", "eds"} <= set(manifest["sources"])
    assert manifest["cia402"]["nmt"] == ["pre-operational", "start"]
    assert any("open-phase mask 00001" in t for _, t in summary["host_events"])


def test_replay_check_is_identical(sil_run, capsys):
    _, out = sil_run
    capsys.readouterr()
    status = hil_main(["replay", "check", str(out / "frames.blf")])
    printed = capsys.readouterr().out
    assert status == 0 and "identical:" in printed, printed


def test_replay_check_sees_a_changed_cia402_host(sil_run, capsys, monkeypatch):
    """The host's SYNC counter computed otherwise: the replay must say the run differs."""
    import enps_drivers.cia402 as cia402
    _, out = sil_run
    monkeypatch.setattr(cia402, "SYNC_OVERFLOW", 239)
    capsys.readouterr()
    status = hil_main(["replay", "check", str(out / "frames.blf")])
    printed = capsys.readouterr().out
    assert status == 1 and "SYNC.Counter: recorded 240, recomputed 1" in printed, printed
