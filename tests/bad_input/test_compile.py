"""``hil compile`` where it cannot compile: one line naming the module and why, exit 2."""

from __future__ import annotations

import pytest

from hil import compiled

pytest.importorskip("Cython", reason="hil compile needs Cython (the compiled extra)")


def test_no_c_compiler(fails, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv(compiled.DIR_VARIABLE, str(tmp_path / "copies"))
    fails(["compile", "--jobs", "1"], compiled.MODULES[0], "did not compile", "no-such-cc")
    assert not (tmp_path / "copies").exists()          # nothing half-written to be loaded


def test_jobs_out_of_range(fails):
    fails(["compile", "--jobs", "0"], "--jobs", ">= 1")
