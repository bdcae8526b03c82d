"""The faulty run beside the healthy one (hil.report.faulty, ``hil report --beside``)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from hil.cli import main
from hil.report.faulty import ripple, ripple_before_after
from hil.report.rundir import load_run


def test_ripple_is_a_sinusoids_rms_over_a_trend():
    # 100 Hz samples (signals.csv at 1 kHz / 10); a 0.3 p.u. ripple on a ramp, then none:
    # the rms of a sinusoid is its amplitude / √2, a ramp's moving mean is the ramp itself
    t = np.arange(0, 20, 0.01)
    trend = 0.1 + 0.02 * t
    tq = trend + np.where(t < 10, 0.3 * np.sin(2 * math.pi * 13.7 * t), 0.0)
    assert ripple(t, tq, 2.0, 9.0) == pytest.approx(0.3 / math.sqrt(2), rel=0.03)
    assert ripple(t, tq, 11.0, 19.0) < 1e-9


@pytest.fixture(scope="module")
def healthy_dir(tmp_path_factory, profiles):
    out = tmp_path_factory.mktemp("runs") / "healthy"
    assert main(["sil", "--cycle", str(profiles / "short12.yaml"), "--estimator", "derivative",
                 "--mechanical", "--out", str(out), "--no-figures"]) == 0
    return out


def test_the_page_shows_the_fault_beside_the_healthy_run(sil_dir, healthy_dir, tmp_path):
    out = tmp_path / "page.html"
    assert main(["report", str(sil_dir), "--beside", str(healthy_dir), "--no-reference",
                 "--out", str(out)]) == 0
    text = out.read_text()
    section = text[text.index("Beside the healthy run"):]
    for stem in ("speed", "torque", "armature"):
        assert f"{stem}: healthy (left) and faulty (right)" in section
    # the scenario (tests/report/conftest.py): phase 1 opens at 5 s, reconfiguration at 7 s
    r = ripple_before_after(load_run(sil_dir))
    assert r["opened_s"] == pytest.approx(5.0, abs=0.002)
    assert r["reconfigured_s"] == pytest.approx(7.0, abs=0.002)
    # the paper (§V.B): the faulty steady state's torque ripple is eliminated by the
    # reconfiguration (the mechanical mode's reconfigured torque is ripple-free)
    assert r["before"] > 0.01 and r["after"] < 0.1 * r["before"]
    assert re.search(r"torque ripple", section)


def test_beside_a_run_that_is_not_emulated_says_so(sil_dir, simulate_dir, tmp_path):
    out = tmp_path / "page.html"
    assert main(["report", str(sil_dir), "--beside", str(simulate_dir), "--no-reference",
                 "--out", str(out)]) == 0
    assert "not an emulated run" in out.read_text()


def test_the_cycles_page_measures_each_run_and_draws_it_beside_the_healthy(
        sil_dir, healthy_dir, tmp_path):
    from hil.lab.faulty_cycles import main as cycles

    page = tmp_path / "cycles.md"
    assert cycles([str(healthy_dir), str(sil_dir), "--write", str(page)]) == 0
    text = page.read_text()
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ")[1:] for line in text.splitlines()
            if line.startswith("| ")}
    # the scenario (tests/report/conftest.py): phase 1 opens at 5 s, reconfigured at 7 s
    assert [c.strip(" |") for c in rows["fault at, s of the cycle"]] == ["–", "5.000"]
    assert [c.strip(" |") for c in rows["fault to reconfiguration, ms"]] == ["–", "2000"]
    scenario = load_run(sil_dir).summary["scenario"]
    for stem in ("speed", "torque", "armature"):
        assert (tmp_path / "cycles" / scenario / f"fault_{stem}.png").stat().st_size > 10_000
        assert f"(cycles/{scenario}/fault_{stem}.png)" in text


def test_the_cycles_page_refuses_a_run_that_is_not_emulated(simulate_dir, sil_dir, capsys):
    from hil.lab.faulty_cycles import main as cycles

    assert cycles([str(simulate_dir), str(sil_dir)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(simulate_dir) in err and "not an emulated run" in err
