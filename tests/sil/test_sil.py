"""Lockstep SIL: the bench under eq. 39 must turn as the full-scale reference does (within
1 % of rated speed), healthy and with the paper's open-phase faults, for both dω/dt
estimators; and the emulated run must reach the supervisor's end states the way the design says."""

import json

import pytest

from hil.cli import main
from hil.results import read_csv


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    d = tmp_path_factory.mktemp("profiles")
    # 30 s: from rest to 500 rpm, phase faults and reconfiguration in the hold, then stop
    (d / "c.yaml").write_text("description: short\npoints: [[0, 0], [1, 0], [8, 500], [24, 500], [30, 0]]\n")
    (d / "one.yaml").write_text("description: one\nevents:\n  - {t: 12, open_phases: [1]}\n"
                                "  - {t: 17, reconfigure: true}\n")
    (d / "two.yaml").write_text("description: two\nevents:\n  - {t: 12, open_phases: [1, 3]}\n"
                                "  - {t: 17, reconfigure: true}\n")
    return d


def sil(tmp_path, short, *extra):
    out = tmp_path / "run"
    code = main(["sil", "--cycle", str(short / "c.yaml"), "--out", str(out), "--no-figures", *extra])
    return code, json.loads((out / "summary.json").read_text()), out


@pytest.mark.parametrize("estimator", ["model", "derivative"])
@pytest.mark.parametrize("scenario", [None, "one.yaml", "two.yaml"])
def test_bench_follows_full_scale_reference_within_1pct(tmp_path, short, estimator, scenario):
    extra = ["--estimator", estimator] + (["--scenario", str(short / scenario)] if scenario else [])
    if estimator == "derivative" and scenario:
        extra.append("--mechanical")   # the estimator is independent of the drive's electrics
    code, summary, out = sil(tmp_path, short, *extra)
    assert code == 0 and summary["final_mode"] == "SAFE" and not summary["failed"]
    assert summary["comparison"]["speed_max_diff_pct_rated"] < 1.0
    # the emulated bench's every frame is taken: its physics keeps the plausibility rules the
    # host derives from the same profile (enps_drivers.plausibility), through faults and FTC too
    assert set(summary["frame_counts"]) == {"GOOD"}
    cols = read_csv(out / "signals.csv")
    if scenario:
        # the drive reconfigured after the scheduled fault: the fault shows in the frame counts
        # only as good frames (no comm fault), and the run's events name the injection
        assert any("inject: open-phase mask" in e[1] for e in summary["host_events"])
        assert any("fault-tolerant references on" in e[1] for e in summary["host_events"])
    assert cols["t_s"].size > 100


def test_manifest_and_trace_are_written(tmp_path, short):
    code, summary, out = sil(tmp_path, short, "--mechanical", "--trace", "--duration", "3")
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["sources"]) == {"ship", "bench", "host", "cycle", "mapping", "dbc"}
    assert (out / "frames.blf").stat().st_size > 0


def test_bad_scenario_exits_2(tmp_path, short, capsys):
    bad = short / "bad.yaml"
    bad.write_text("description: bad\nevents:\n  - {t: 12, open_phases: [1, 2, 3]}\n")
    assert main(["sil", "--cycle", str(short / "c.yaml"), "--scenario", str(bad),
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "beyond the drive's fault tolerance" in err and err.count("\n") == 1
