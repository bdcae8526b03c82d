"""``hil lab NAME [ARGS...]``: one module of the lab (hil.lab: studies, benchmarks and
self-checks), run as ``python -m hil.lab.NAME ARGS...`` runs it.

The modules are listed from the package's directory and imported only when one is run, so that
``hil --help`` does not pay for them.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys


def lab_modules() -> list[str]:
    """The names of hil.lab's modules, without importing any of them."""
    import hil.lab

    return sorted(m.name for m in pkgutil.iter_modules(hil.lab.__path__)
                  if not m.name.startswith("_"))


def add_parser(subparsers) -> None:
    names = lab_modules()
    p = subparsers.add_parser(
        "lab",
        description="Run one module of hil.lab with the arguments that follow its name, as "
                    "`python -m hil.lab.NAME ARGS...` does; `hil lab NAME --help` shows its own.",
        epilog="example: hil lab bench_codec --repeat 5 --number 500")
    p.add_argument("name", choices=names, metavar="NAME", help=f"one of: {', '.join(names)}")
    p.add_argument("args", nargs=argparse.REMAINDER, metavar="ARGS", help="the module's arguments")
    p.set_defaults(func=run)


def run(args) -> int:
    module = importlib.import_module(f"hil.lab.{args.name}")
    # the module's parser names itself after argv[0]: its usage and errors say "hil lab NAME"
    argv0, sys.argv[0] = sys.argv[0], f"hil lab {args.name}"
    try:
        return module.main(args.args)
    finally:
        sys.argv[0] = argv0
