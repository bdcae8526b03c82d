"""Bad study files and sweep arguments: one line naming the file and the key, exit 2."""

import pytest

GOOD_BASE = "base: {command: sil, mechanical: true, duration: 2}\n"

ROWS = [
    ("not a mapping", "- 1\n", ["study.yaml", "mapping"]),
    ("unknown top key", GOOD_BASE + "axes: {delay: [0]}\nextra: 1\n", ["extra", "unknown key"]),
    ("unknown base key", "base: {comand: sil}\naxes: {delay: [0]}\n", ["base.comand", "unknown key"]),
    ("bad command", "base: {command: run}\naxes: {delay: [0]}\n", ["base.command", "sil or simulate"]),
    ("no axes", GOOD_BASE, ["axes", "at least one axis"]),
    ("unknown axis", GOOD_BASE + "axes: {speed: [1]}\n", ["axes.speed", "unknown axis"]),
    ("axis not a list", GOOD_BASE + "axes: {delay: 3}\n", ["axes.delay", "non-empty list"]),
    ("delay out of range", GOOD_BASE + "axes: {delay: [0, 51]}\n", ["point 1", "delay", "0-50"]),
    ("bad estimator value", GOOD_BASE + "axes: {estimator: [model, kalman]}\n",
     ["point 1", "estimator", "kalman"]),
    ("no such profile key", GOOD_BASE + "axes: {host.supervisor.no_such: [1]}\n",
     ["host.supervisor.no_such", "unknown key"]),
    ("profile value out of range", GOOD_BASE + "axes: {host.rate_hz: [1000, 10]}\n",
     ["point 1", "rate_hz", ">= 100"]),
    ("fault time outside the cycle", GOOD_BASE.replace("}", ", scenario: open_phase_1}")
     + "axes:\n  scenario.events[0].t: [500]\n", ["point 0", "events[0].t", "outside the cycle"]),
    ("fault after its reconfiguration", GOOD_BASE.replace("}", ", scenario: open_phase_1}")
     + "axes:\n  scenario.events[0].t: [80]\n", ["point 0", "events[1].t", "before the previous"]),
    ("scenario key without a scenario", GOOD_BASE + "axes:\n  scenario.events[0].t: [5]\n",
     ["scenario.events[0].t", "no scenario profile"]),
    ("unknown cycle", GOOD_BASE + "axes: {cycle: [no_such_cycle]}\n", ["point 0", "no_such_cycle"]),
    ("bad sampling", GOOD_BASE + "axes: {delay: [0]}\nsampling: {method: sobol}\n",
     ["sampling.method", "grid or random"]),
    ("random without seed", GOOD_BASE + "axes: {delay: [0]}\nsampling: {method: random, points: 3}\n",
     ["sampling.seed", "integer"]),
    ("random range reversed", GOOD_BASE
     + "axes: {host.rate_hz: {min: 900, max: 500}}\nsampling: {method: random, points: 3, seed: 1}\n",
     ["axes.host.rate_hz", "min <= max"]),
    ("grid too large", GOOD_BASE + "axes: {delay: [" + ", ".join(["0"] * 400) + "], "
     "estimator: [" + ", ".join(["model"] * 400) + "]}\n", ["axes", "160,000 points"]),
]


@pytest.mark.parametrize("name, text, words", ROWS, ids=[r[0] for r in ROWS])
def test_bad_study_file(fails, tmp_path, name, text, words):
    study = tmp_path / "study.yaml"
    study.write_text(text)
    fails(["sweep", study, "--out", tmp_path / "out", "--workers", "0"], *words)


def test_missing_study_file(fails, tmp_path):
    fails(["sweep", tmp_path / "none.yaml", "--workers", "0"], "none.yaml", "no such file")


def test_bad_scheduler_address(fails, tmp_path):
    study = tmp_path / "study.yaml"
    study.write_text(GOOD_BASE + "axes: {delay: [0]}\n")
    fails(["sweep", study, "--scheduler", "8786"], "--scheduler", "tcp://")


def test_negative_workers(fails, tmp_path):
    fails(["sweep", tmp_path / "s.yaml", "--workers", "-1"], "--workers")
