"""Running a study: the cache (a rerun computes nothing, an extended grid only what is new), a
failed point recorded while the sweep goes on, one process and a LocalCluster giving the same
table."""

import copy

import pytest

from hil.sweep.point import FIGURES, evaluate
from hil.sweep.runner import Cache, run_points
from hil.sweep.study import load_study
from hil.sweep.table import csv_text, digest, rows

BASE = ("base: {command: sil, mechanical: true, duration: 2, "
        "profiles: {host.supervisor.link_timeout_ticks: 8}}\n")


def study(tmp_path, axes, base=BASE):
    f = tmp_path / "study.yaml"
    f.write_text(base + axes)
    return load_study(f)


class Counting:
    """A stand-in for a point's run that counts its calls (figures from the inputs)."""

    def __init__(self):
        self.calls = 0

    def __call__(self, inputs):
        self.calls += 1
        return {f: inputs["delay"] for f in FIGURES}


def test_rerun_computes_nothing_and_an_extended_grid_only_the_new_points(tmp_path):
    s = study(tmp_path, "axes: {estimator: [model, derivative], delay: [0, 1, 2]}\n")
    cache, run = Cache(tmp_path / "cache"), Counting()
    first = rows(s, run_points(s.points, cache, workers=0, evaluate_fn=run))
    assert run.calls == 6
    again = rows(s, run_points(s.points, cache, workers=0, evaluate_fn=run))
    assert run.calls == 6
    assert csv_text(again) == csv_text(first)
    wider = study(tmp_path, "axes: {estimator: [model, derivative], delay: [0, 1, 2, 3]}\n")
    run_points(wider.points, cache, workers=0, evaluate_fn=run)
    assert run.calls == 6 + 2


def test_a_failed_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    s = study(tmp_path, "axes: {delay: [0, 1, 2]}\n")
    broken = copy.deepcopy(s.points[1].inputs)
    broken["sources"]["cycle"]["text"] = "points: [[0, 0], [1]]\n"   # a point of one number
    fake = Counting()

    def run(inputs):
        return evaluate(broken) if inputs["delay"] == 1 else fake(inputs)

    table = rows(s, run_points(s.points, Cache(tmp_path / "cache"), workers=0, evaluate_fn=run))
    assert fake.calls == 2                                 # points 0 and 2 both ran
    assert [bool(r["error"]) for r in table] == [False, True, False]
    assert table[1]["error"].startswith("ConfigError") and "cycle" in table[1]["error"]
    assert table[2]["speed_max_pct"] == 2


@pytest.mark.slow
def test_one_process_and_a_local_cluster_give_the_same_table(tmp_path):
    pytest.importorskip("dask.distributed")
    # 4 s: the shaft is still at rest for the first 2 s of maneuver_120s
    s = study(tmp_path, "axes: {estimator: [model, derivative], delay: [0, 3]}\n",
              BASE.replace("duration: 2", "duration: 4"))
    local = rows(s, run_points(s.points, Cache(tmp_path / "a"), workers=0))
    cluster = rows(s, run_points(s.points, Cache(tmp_path / "b"), workers=2, dashboard=False))
    assert not any(r["error"] for r in local), [r["error"] for r in local]
    # the points differ (a table of equal rows would match for any order or mix-up)
    assert len({r["speed_max_pct"] for r in local}) == 4
    assert csv_text(cluster) == csv_text(local)
    assert digest(cluster) == digest(local)


def test_without_dask_the_default_runs_in_this_process(tmp_path, monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, "dask.distributed", None)   # import fails: not installed
    s = study(tmp_path, "axes: {delay: [0, 1]}\n")
    run, said = Counting(), []
    run_points(s.points, Cache(tmp_path / "cache"), evaluate_fn=run, say=said.append)
    assert run.calls == 2
    assert len(said) == 1 and "not installed" in said[0]
