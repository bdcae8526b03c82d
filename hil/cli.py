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
    "compile": "compile the per-tick Python with Cython (optional; faster sil runs)",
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


#: what a bus left off the command line comes to, for every command that opens one
PYTHON_CAN_CONFIG = ("python-can's configuration alone (the [default] section of ~/.canrc, "
                     "~/can.conf or /etc/can.conf; CAN_INTERFACE, CAN_CHANNEL, CAN_BITRATE)")


def add_bus_arguments(parser: argparse.ArgumentParser, omitted: str = PYTHON_CAN_CONFIG) -> None:
    """The bus options of every command that opens one, as python-can's own tools (can.logger,
    can.viewer) spell them, and the ``--bus`` shorthand; ``omitted`` says what the command does
    when none is given. Read back with :func:`bus_from_args` (enps_drivers.bus builds the bus)."""
    g = parser.add_argument_group(
        "bus", f"python-can's options (as can.logger takes them), or --bus as their shorthand; "
               f"what they leave out comes from python-can's configuration. None given: {omitted}.")
    g.add_argument("--bus", metavar="SPEC",
                   help="INTERFACE:CHANNEL[@BITRATE], e.g. socketcan:vcan0, socketcan:can0@1000000, "
                        "virtual:bench, pcan:PCAN_USBBUS1@500000; for slcan the @ gives the serial "
                        "speed as python-can reads it (slcan:/dev/ttyACM0@115200 -b 500000)")
    g.add_argument("-i", "--interface", metavar="INTERFACE",
                   help="python-can interface: socketcan, pcan, kvaser, vector, slcan, virtual, …")
    g.add_argument("-c", "--channel", metavar="CHANNEL", help="e.g. can0, vcan0, PCAN_USBBUS1, /dev/ttyACM0")
    # the range of enps_drivers.bus.BITRATE_RANGE (not imported: it would import python-can)
    g.add_argument("-b", "--bitrate", type=number(int, ge=1_000, le=1_000_000), metavar="BITRATE",
                   help="bit rate, bit/s (classic CAN and CAN FD's arbitration phase: 1 Mbit/s at most)")
    # CAN FD's data phase: SIC transceivers run 8 Mbit/s and a few adapters offer more
    g.add_argument("--data-bitrate", type=number(int, ge=1_000, le=16_000_000), metavar="BITRATE",
                   help="CAN FD data-phase bit rate, bit/s (with --fd)")
    g.add_argument("--fd", action="store_true", default=None, help="open the bus for CAN FD")
    g.add_argument("--bus-kwargs", nargs="+", action="extend", type=_bus_kwarg, metavar="KEY=VALUE",
                   help="more keyword arguments of the python-can interface, e.g. "
                        "--bus-kwargs app_name=MyApp serial=1234 (values cast as python-can "
                        "casts them: 5 an int, 0.5 a float, true a bool)")


def _bus_kwarg(text: str) -> tuple[str, int | float | bool | str]:
    """One ``KEY=VALUE`` of --bus-kwargs, its value cast as python-can's own command line does."""
    key, sep, value = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (a python-can keyword), got {text!r}")
    from can.util import cast_from_string   # only when the option is given
    return key, cast_from_string(value)


def bus_from_args(args):
    """The enps_drivers.bus.BusConfig the options of :func:`add_bus_arguments` give (BusError, exit
    2, when two of them give the same thing)."""
    from enps_drivers.bus import bus_config
    return bus_config(args.bus, interface=args.interface, channel=args.channel,
                      bitrate=args.bitrate, data_bitrate=args.data_bitrate, fd=args.fd,
                      bus_kwargs=dict(args.bus_kwargs or ()))


def bus_argv(settings: dict) -> list[str]:
    """The options of :func:`add_bus_arguments` that open the bus ``settings`` (a dict of
    enps_drivers.bus.bus_settings) in another ``hil`` process."""
    names = {"interface": "-i", "channel": "-c", "bitrate": "-b", "data_bitrate": "--data-bitrate"}
    argv, extra = [], []
    for key, value in settings.items():
        if value is None or key == "can_filters":
            continue
        if key in names:
            argv += [names[key], str(value)]
        elif key == "fd":
            argv += ["--fd"] if value else []
        else:
            extra.append(f"{key}={value}")
    return argv + (["--bus-kwargs", *extra] if extra else [])


def plot_file(text: str) -> Path:
    """argparse type of a --plot FILE: a name whose extension matplotlib can write."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = Path(text).suffix.lower().lstrip(".")
    if suffix not in formats:
        raise argparse.ArgumentTypeError(f"cannot draw to {text!r}: give a file ending in "
                                         f"{', '.join('.' + f for f in sorted(formats))}")
    return Path(text)
