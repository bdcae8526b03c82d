"""The ``hil`` command. Each subcommand is a module ``hil.commands.<name>`` exposing
``add_parser(subparsers)``, which registers its parser and sets ``func(args) -> int``.

The list below is the order ``hil --help`` shows; a user's mistake prints one line
``hil: <file>: <key>: <what is wrong>`` and exits 2 (``--debug`` shows the traceback).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import typing
from typing import Callable

from hil import __version__
from hil.config import bounds, check_number
from hil.errors import ConfigError, HilError

COMMANDS = (
    "demo",
    "simulate",
    "sil",
    "run",
    "bench",
    "replay",
    "monitor",
    "report",
    "propeller",
    "resistance",
    "busload",
    "lab",
    "sweep",
)


class _Parser(argparse.ArgumentParser):
    """argparse, whose mistakes are one line like every other (the usage is a --help away)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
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
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad argument (its line is printed), --help, --version
        return exc.code if isinstance(exc.code, int) else 2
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


def number(kind: type = float, *, like: tuple[type, str] | None = None, unit: str = "",
           gt: float | None = None, ge: float | None = None, lt: float | None = None,
           le: float | None = None) -> Callable[[str], int | float]:
    """The argparse ``type`` of every numeric option: a finite ``kind`` (int or float) within
    bounds, checked as a profile value is (hil.config.check_number). ``like=(Class, "field")``
    takes the kind, unit and range of a profile field, so that ``--rate`` refuses what
    ``rate_hz`` in the host profile refuses."""
    if like is not None:
        cls, name = like
        meta = next(f.metadata for f in dataclasses.fields(cls) if f.name == name)
        kind = typing.get_type_hints(cls)[name]
    else:
        meta = bounds(unit=unit, gt=gt, ge=ge, lt=lt, le=le)
    if not any(meta[b] is not None for b in ("gt", "ge")) or \
            not any(meta[b] is not None for b in ("lt", "le")):
        raise ValueError("a command-line number needs a lower and an upper bound")

    def parse(text: str) -> int | float:
        try:
            value = kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        try:
            return check_number(value, meta, "", None)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(exc.reason) from None

    parse.__name__ = kind.__name__  # argparse names the type in its own messages
    return parse


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    """The profiles of a host session (hil.session.open_session), spelled once for sil and run."""
    parser.add_argument("--cycle", default="maneuver_120s", help="navigation cycle (default: maneuver_120s)")
    parser.add_argument("--scenario", default=None, help="fault scenario (name or YAML path)")
    parser.add_argument("--ship", default="ship", help="ship profile (default: profiles/ship.yaml)")
    parser.add_argument("--bench", default="bench", help="bench profile (default: profiles/bench.yaml)")
    parser.add_argument("--host", default="host", help="host profile (default: profiles/host.yaml)")
    parser.add_argument("--estimator", choices=("model", "derivative"), default=None,
                        help="dω/dt estimator of eq. 39 (default: the host profile's)")
    parser.add_argument("--duration", type=duration_s, default=None,
                        help="stop after this many seconds of cycle")


def duration_s(text: str) -> float:
    """--duration of a run: more than 0 s, at most the longest cycle (hil.cycles.MAX_CYCLE_S)."""
    from hil.cycles import MAX_CYCLE_S
    return number(unit="s", gt=0, le=MAX_CYCLE_S)(text)


#: --cpu: a CPU of the kernel's affinity mask, which holds 0-1023 (CPU_SETSIZE)
cpu_index = number(int, ge=0, le=1023)
#: a bus-load limit: a fraction of the bit rate
load_fraction = number(gt=0, le=1)


def add_bus_argument(parser: argparse.ArgumentParser, required: bool = False) -> None:
    """The one spelling of the bus option for every command (see drivers.bus.open_bus)."""
    parser.add_argument(
        "--bus", metavar="SPEC", required=required,
        help="INTERFACE:CHANNEL[@BITRATE], e.g. socketcan:vcan0, socketcan:can0@1000000, "
             "virtual:bench, pcan:PCAN_USBBUS1@500000; omitted: python-can's config file "
             "and CAN_INTERFACE/CAN_CHANNEL environment variables",
    )
