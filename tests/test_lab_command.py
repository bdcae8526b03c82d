"""``hil lab NAME ARGS``: runs hil.lab.NAME's main with ARGS; every module of the package is
offered; ``hil --help`` imports none of them (they are imported when run)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import hil.lab
from hil.cli import main
from hil.commands.lab import lab_modules
from hil.lab import dbc_doc


def test_runs_the_module_with_its_arguments(tmp_path, monkeypatch):
    assert main(["lab", "dbc_doc", "--check"]) == 0          # the committed drivers/README.md
    stale = tmp_path / "README.md"
    stale.write_text("stale\n", encoding="utf-8")
    monkeypatch.setattr(dbc_doc, "OUT", stale)
    # --check reached the module: it reports the stale file (exit 1) instead of rewriting it
    assert main(["lab", "dbc_doc", "--check"]) == 1
    assert stale.read_text(encoding="utf-8") == "stale\n"


def test_offers_every_module_of_the_package():
    files = {p.stem for p in Path(hil.lab.__file__).parent.glob("*.py") if p.stem[0] != "_"}
    assert files and set(lab_modules()) == files


def test_building_the_cli_imports_no_lab_module():
    code = ("import sys; from hil.cli import build_parser; build_parser(); "
            "print(sorted(m for m in sys.modules if m.startswith('hil.lab.')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
