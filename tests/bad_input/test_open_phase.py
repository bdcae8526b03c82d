"""A scenario's reconfiguration key (hil.scenario, hil.machines.open_phase): a bad value, and a
detected reconfiguration that also schedules one, are refused naming the file and the key."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize("body, key, words", [
    ("reconfiguration: sometimes\nevents: []\n", "reconfiguration", "scheduled"),
    ("reconfiguration: detected\nevents:\n  - {t: 1, open_phases: [1]}\n"
     "  - {t: 2, reconfigure: true}\n", "events[1].reconfigure", "schedules no reconfiguration"),
])
def test_a_bad_reconfiguration_is_refused(fails, tmp_path, body, key, words):
    p = tmp_path / "scenario.yaml"
    p.write_text("description: test\n" + body)
    fails(["sil", "--mechanical", "--no-figures", "--out", tmp_path / "run", "--scenario", p],
          str(p), key, words)


def test_a_detected_reconfiguration_needs_the_electrical_model(fails, tmp_path):
    p = tmp_path / "detected.yaml"
    p.write_text("description: test\nreconfiguration: detected\nevents: []\n")
    fails(["sil", "--mechanical", "--no-figures", "--out", tmp_path / "run", "--scenario", p],
          "detected", "reconfiguration", "electrical")
