"""Study files: axes expansion (grid, seeded random), values written into the profiles, keys."""

import dataclasses

from hil.session.config import session_from_manifest
from hil.sweep.study import code_version, load_study, point_key

BASE = "base: {command: sil, mechanical: true, duration: 2}\n"


def study(tmp_path, text):
    f = tmp_path / "study.yaml"
    f.write_text(BASE + text)
    return load_study(f)


def test_grid_is_every_combination_last_axis_fastest(tmp_path):
    s = study(tmp_path, "axes:\n  estimator: [model, derivative]\n  delay: [0, 1, 2]\n"
                        "  host.rate_hz: [500, 1000, 2000, 4000]\n")
    assert len(s.points) == 2 * 3 * 4
    combos = {tuple(p.values.values()) for p in s.points}
    assert len(combos) == 24
    assert s.points[0].values == {"estimator": "model", "delay": 0, "host.rate_hz": 500}
    assert s.points[1].values == {"estimator": "model", "delay": 0, "host.rate_hz": 1000}
    assert s.points[-1].values == {"estimator": "derivative", "delay": 2, "host.rate_hz": 4000}


def test_random_is_reproducible_by_seed_and_within_the_ranges(tmp_path):
    text = ("axes:\n  estimator: [model, derivative]\n  host.rate_hz: {min: 500, max: 2000}\n"
            "sampling: {method: random, points: 12, seed: SEED}\n")
    a = study(tmp_path, text.replace("SEED", "7"))
    b = study(tmp_path, text.replace("SEED", "7"))
    c = study(tmp_path, text.replace("SEED", "8"))
    assert len(a.points) == 12
    assert [p.values for p in a.points] == [p.values for p in b.points]
    assert [p.values for p in a.points] != [p.values for p in c.points]
    assert all(500 <= p.values["host.rate_hz"] <= 2000 for p in a.points)
    assert {p.values["estimator"] for p in a.points} <= {"model", "derivative"}


def test_a_value_reaches_the_point_session(tmp_path):
    s = study(tmp_path, "axes:\n  host.rate_hz: [500, 2000]\n  scenario: [open_phase_1]\n"
                        "  scenario.events[0].t: [30.5]\n")
    for p, rate in zip(s.points, (500, 2000)):
        session = session_from_manifest(p.inputs)
        assert session.settings.dt == 1.0 / rate
        assert session.scenario.events[0].t == 30.5
        assert session.scenario.events[1].t == 72.0     # profiles/scenarios/open_phase_1.yaml
        assert session.bench.electrical is False        # mechanical: true


def test_keys_follow_the_inputs(tmp_path):
    s = study(tmp_path, "axes:\n  delay: [1, 1, 2]\n")
    k = [p.key for p in s.points]
    assert k[0] == k[1] != k[2]
    changed = dataclasses.replace(s.points[0]).inputs | {"delay": 3}
    assert point_key(changed, code_version()) != k[0]
    assert point_key(s.points[0].inputs, "another code version") != k[0]
    assert point_key(s.points[0].inputs, code_version()) == k[0]
