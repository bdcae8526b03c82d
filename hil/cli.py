"""The ``hil`` command. Each subcommand is a module ``hil.commands.<name>`` exposing
``add_parser(subparsers)``, which registers its parser and sets ``func(args) -> int``.

COMMANDS below lists them with their one-line help, in the order ``hil --help`` shows; only
the module of the command being run is imported (``hil --help`` imports none), so a command's
module keeps its top-level imports light. A user's mistake prints one line
``hil: <file>: <key>: <what is wrong>`` and exits 2 (``--debug`` shows the traceback).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import typing
from pathlib import Path
from typing import Callable

from hil import __version__
from hil.config import bounds, check_number
from hil.errors import ConfigError, HilError

#: name -> one-line help; adding a command is one line here and its module hil.commands.<name>
COMMANDS = {
    "demo": "emulator + real-time host on one bus: maneuver with a phase fault",
    "simulate": "full-scale reference simulation of the ship (§IV)",
    "sil": "host + software bench in lockstep, no bus (software in the loop)",
    "run": "real-time host over CAN against a bench or the emulator",
    "bench": "run the software bench emulator (drive + DC load + shaft) on a bus",
    "replay": "replay a logged CAN trace: check, play, live, export",
    "monitor": "live decoded view of the bench traffic",
    "console": "the operator's web console of a run: live plots and controls",
    "report": "HTML report of a run directory (figures, timing, frames, events)",
    "propeller": "open-water curves of the B-series propeller (Fig. 3) as CSV",
    "resistance": "hull resistance Rt and effective power against speed (Fig. 4)",
    "busload": "worst-case CAN bus load of the bench schedule",
    "check": "bring-up report of a bench on the bus, before any torque",
    "send": "send one bench frame, encoded by the DBC (counter and CRC filled)",
    "sweep": "run a study file's points (sil or simulate) into one table, on Dask or here",
    "lab": "run a study, benchmark or self-check (hil.lab)",
}


class _Parser(argparse.ArgumentParser):
    """argparse, whose mistakes are one line like every other (the usage is a --help away)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``hil``, with the full parser of ``command`` only (its module imported);
    every other command is its name and help, enough for ``hil --help`` and for choosing."""
    parser = _Parser(
        prog="hil",
        description="Hardware-in-the-Loop runtime for an electric naval propulsion system "
                    "(Nounou et al., IEEE TVT 2018).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, summary in COMMANDS.items():
        if name == command:
            importlib.import_module(f"hil.commands.{name}").add_parser(sub)
        else:
            sub.add_parser(name, help=summary)
    return parser


def _command(argv: list[str]) -> str | None:
    """The command named in ``argv``: its first word that is not an option of ``hil`` itself."""
    return next((word for word in argv if not word.startswith("-")), None)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(_command(argv))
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
    """The profiles of a host session (hil.session.config.open_session), spelled once for sil and run."""
    parser.add_argument("--cycle", default="maneuver_120s", help="navigation cycle (default: maneuver_120s)")
    parser.add_argument("--scenario", default=None, help="fault scenario (name or YAML path)")
    parser.add_argument("--ship", default="ship", help="ship profile (default: profiles/ship.yaml)")
    parser.add_argument("--bench", default="bench", help="bench profile (default: profiles/bench.yaml)")
    parser.add_argument("--host", default="host", help="host profile (default: profiles/host.yaml)")
    parser.add_argument("--estimator", choices=("model", "derivative"), default=None,
                        help="dω/dt estimator of eq. 39 (default: the host profile's)")
    parser.add_argument("--duration", type=duration_s, default=None,
                        help="stop after this many seconds of cycle")
    add_mapping_argument(parser)


def add_mapping_argument(parser: argparse.ArgumentParser, what: str = "the host speaks",
                         default: str = "the host profile's mapping key, else the bench "
                                        "DBC's own") -> None:
    """The one spelling of the driver-mapping option (drivers/mapping.py): the protocol of
    another bench, a YAML file naming its DBC; it wins over the host profile's ``mapping``."""
    parser.add_argument("--mapping", metavar="FILE", default=None,
                        help=f"driver mapping (YAML) of the protocol {what} (default: {default})")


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


def plot_file(text: str) -> Path:
    """argparse type of a --plot FILE: a name whose extension matplotlib can write."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = Path(text).suffix.lower().lstrip(".")
    if suffix not in formats:
        raise argparse.ArgumentTypeError(f"cannot draw to {text!r}: give a file ending in "
                                         f"{', '.join('.' + f for f in sorted(formats))}")
    return Path(text)
