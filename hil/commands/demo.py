"""``hil demo``: the README's main job."""

from __future__ import annotations

import argparse
import sys

from hil.cli import add_bus_arguments, add_mapping_argument, bus_from_args, duration_s
from hil.console.launch import add_console_arguments
from hil.rundir import add_out_arguments


def add_parser(sub) -> None:
    p = sub.add_parser(
        "demo",
        description="Start the bench emulator and the host on socketcan:vcan0 (or an in-process "
                    "virtual bus), run maneuver_120s with phase 1 opening and the drive "
                    "reconfiguring, and write a run directory with figures against the reference.",
        epilog="example: hil demo   (then: hil replay check runs/latest/frames.blf)",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(p, omitted="socketcan:vcan0 when it is up, else python-can's in-process "
                                 "virtual bus (python-can's configuration is not read: the demo "
                                 "puts an emulator on the bus, so only on one named here)")
    p.add_argument("--cycle", default="maneuver_120s", help="navigation cycle (default: maneuver_120s)")
    p.add_argument("--scenario", default="open_phase_1",
                   help="fault scenario (default: open_phase_1: phase 1 opens, then reconfiguration)")
    p.add_argument("--duration", type=duration_s, default=None, help="stop after this many seconds")
    add_out_arguments(p, "demo")
    p.add_argument("--no-rt", action="store_true", help="do not ask for real-time scheduling")
    add_mapping_argument(p, "the host and the emulator speak")
    add_console_arguments(p)
    p.set_defaults(func=run, host="host")


def run(args) -> int:
    # imported here, not at the top: `hil demo --help` should not pay for them (python-can, numpy)
    from hil.session.demo import run_demo
    from hil.rundir import run_folder
    from hil.session.config import open_session

    from enps_drivers.bus import bus_settings

    bus_cfg = bus_from_args(args)
    bus = None if bus_cfg.empty else bus_settings(bus_cfg)
    session = open_session(cycle=args.cycle, scenario=args.scenario, duration=args.duration,
                           mapping=args.mapping)
    out = run_folder(args.out, "demo", session.cycle.name, args.overwrite)
    code, summary = run_demo(session, out, realtime=not args.no_rt, console_args=args,
                             bus=bus)
    if code:
        print(f"hil: demo ended {summary['final_mode']}: {summary['reason'] or summary['error']}",
              file=sys.stderr)
    return code
