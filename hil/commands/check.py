"""``hil check``: the bring-up report of a bench on a bus, before any torque."""

from __future__ import annotations

import argparse
import json
import sys

from hil.cli import add_bus_arguments, bus_from_args, number


def add_parser(sub) -> None:
    p = sub.add_parser(
        "check", help="bring-up check of the bench on a bus (nothing enabled, zero torque)",
        description="Open the adapter, read the bus state and error frames, ask each controller "
                    "for its protocol version, send N disabled zero-torque HOST_CMDs at the tick "
                    "rate and time the answers, list frames of unknown IDs. One verdict a line; "
                    "exit 0 only when every line holds, 1 otherwise.",
        epilog="example: hil check --bus socketcan:can0@1000000",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(p)
    p.add_argument("--host", default="host", help="host profile (tick rate, link timeout)")
    p.add_argument("--rate", type=number(like=(_host_file(), "rate_hz")), default=None,
                   help="tick rate, Hz (default: the host profile's)")
    p.add_argument("--commands", type=number(int, ge=1, le=1_000_000), default=1000, metavar="N",
                   help="disabled HOST_CMDs to time (default 1000)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def _host_file():
    from hil.host.config import HostFile
    return HostFile


def run(args) -> int:
    from enps_drivers.bus import bus_settings, describe, open_bus
    from hil.bringup import Line, Report, check
    from hil.errors import BusError
    from hil.host.config import load_host_file

    host = load_host_file(args.host)
    rate = args.rate if args.rate is not None else host.rate_hz
    settings = bus_settings(bus_from_args(args))   # malformed, conflicting or none: exit 2
    bitrate, where = settings.get("bitrate"), describe(settings)
    try:
        bus = open_bus(settings)
    except BusError as exc:
        report = Report(lines=[Line("adapter", False, str(exc))])
    else:
        with bus:
            report = check(bus, rate, args.commands, host.supervisor.link_timeout_ticks, bitrate)
        report.lines.insert(0, Line("adapter", True, f"{where} opened ({type(bus).__name__})"))
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        _print(report, where, rate, args.commands)
    return 0 if report.ok else 1


def _print(report, where: str, rate: float, commands: int) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"bring-up check on {where}: {commands} disabled commands at {rate:g} Hz")
    for col in ("check", "verdict", "detail"):
        t.add_column(col, overflow="fold")
    for line in report.lines:
        verdict = {True: "[green]ok[/]", False: "[red]FAIL[/]", None: "–"}[line.ok]
        t.add_row(line.check, verdict, line.text)
    t.caption = "all checks hold" if report.ok else "bench NOT ready"
    Console(file=sys.stdout).print(t)
