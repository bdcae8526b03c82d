"""``hil --help`` and a command's ``--help`` build the parser without the heavy libraries: the
command table names every command without importing its module, and the modules of the commands
below import matplotlib, scipy and asammdf (python-can loads it) only when they run."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("matplotlib", "scipy", "asammdf")


@pytest.mark.parametrize("argv", [[], ["sil"], ["run"], ["replay"], ["demo"], ["monitor"],
                                  ["report"], ["lab"], ["bench"], ["busload"],
                                  ["simulate"], ["propeller"], ["resistance"]])
def test_help_imports_no_heavy_library(argv):
    code = ("import sys; from hil.cli import build_parser, _command; "
            f"build_parser(_command({argv!r})).format_help(); "
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", f"hil {' '.join(argv)} --help imported {done.stdout.strip()}"


def test_help_of_the_whole_command_imports_no_command_module():
    code = ("import sys; from hil.cli import build_parser; build_parser(); "
            "print(sorted(m for m in sys.modules if m.startswith('hil.commands.')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
