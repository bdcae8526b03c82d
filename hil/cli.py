"""The ``hil`` command. Each subcommand is a module ``hil.commands.<name>`` exposing
``add_parser(subparsers)``, which registers its parser and sets ``func(args) -> int``.

The list below is the order ``hil --help`` shows; a user's mistake prints one line
``hil: <file>: <key>: <what is wrong>`` and exits 2 (``--debug`` shows the traceback).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from hil import __version__
from hil.errors import HilError

COMMANDS = (
    "demo",
    "simulate",
    "sil",
    "run",
    "bench",
    "replay",
    "monitor",
    "console",
    "report",
    "propeller",
    "resistance",
    "busload",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hil",
        description="Hardware-in-the-Loop runtime for an electric naval propulsion system "
                    "(Nounou et al., IEEE TVT 2018).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"hil.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"hil.commands.{name}":
                continue  # not built yet
            raise
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except HilError as exc:
        if args.debug:
            raise
        print(f"hil: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hil: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.: not an error of ours
        sys.stderr.close()
        return 0


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    """The profiles of a host session (hil.session.open_session), spelled once for sil and run."""
    parser.add_argument("--cycle", default="maneuver_120s", help="navigation cycle (default: maneuver_120s)")
    parser.add_argument("--scenario", default=None, help="fault scenario (name or YAML path)")
    parser.add_argument("--ship", default="ship", help="ship profile (default: profiles/ship.yaml)")
    parser.add_argument("--bench", default="bench", help="bench profile (default: profiles/bench.yaml)")
    parser.add_argument("--host", default="host", help="host profile (default: profiles/host.yaml)")
    parser.add_argument("--estimator", choices=("model", "derivative"), default=None,
                        help="dω/dt estimator of eq. 39 (default: the host profile's)")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds of cycle")


def add_bus_argument(parser: argparse.ArgumentParser, required: bool = False) -> None:
    """The one spelling of the bus option for every command (see drivers.bus.open_bus)."""
    parser.add_argument(
        "--bus", metavar="SPEC", required=required,
        help="INTERFACE:CHANNEL[@BITRATE], e.g. socketcan:vcan0, socketcan:can0@1000000, "
             "virtual:bench, pcan:PCAN_USBBUS1@500000; omitted: python-can's config file "
             "and CAN_INTERFACE/CAN_CHANNEL environment variables",
    )
