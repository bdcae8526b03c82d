"""``hil console --attach RUN``: the operator console on a host already running."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.console.launch import read_info


def add_parser(sub) -> None:
    p = sub.add_parser(
        "console", help="operator console (web page) on a running host",
        description="Serve the operator console of the host writing the run directory RUN "
                    "(hil run or hil demo): live plots, instruments, ESTOP, stop, manual "
                    "throttle, fault injection, live parameters, markers (docs/console.md).",
        epilog="example: hil console --attach runs/run",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--attach", type=Path, required=True, metavar="RUN", help="the run directory")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                   help="address (default 127.0.0.1; another needs the token printed at start)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765)")
    p.set_defaults(func=run)


def run(args) -> int:
    read_info(args.attach)           # one clear line if RUN is not a console's run
    from hil.console.server import main
    return main([str(args.attach), "--bind", args.bind, "--port", str(args.port)])
