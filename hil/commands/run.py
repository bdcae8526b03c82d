"""``hil run``: the real-time host against a real bench or the emulator."""

from __future__ import annotations

import argparse
import sys

from hil.cli import add_bus_arguments, add_session_arguments, bus_from_args, cpu_index, load_fraction
from hil.console.launch import add_console_arguments, console_from_args
from hil.record import FRAME_FORMATS
from hil.rundir import add_checkpoint_argument, add_out_arguments


def add_parser(sub) -> None:
    p = sub.add_parser(
        "run",
        description="Run the navigation cycle in real time: each tick, read the drive and load "
                    "feedback, step the ship model, compute the eq. 39 load torque and send "
                    "HOST_CMD. Writes frames, signals.csv, timing.csv, manifest.json, summary.json.",
        epilog="example: hil run --bus socketcan:vcan0 --cycle maneuver_120s --scenario open_phase_1 "
               "--inject --out runs/run",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(p)
    add_session_arguments(p)
    p.add_argument("--inject", action="store_true",
                   help="send the scenario's faults as BENCH_CTRL (emulator only; a real bench "
                        "ignores it); without it the scenario only times the reconfiguration")
    p.add_argument("--format", choices=FRAME_FORMATS, default="blf", help="frame log format")
    add_out_arguments(p, "run")
    add_checkpoint_argument(p)
    p.add_argument("--no-rt", action="store_true", help="do not ask for SCHED_FIFO/mlockall")
    p.add_argument("--cpu", type=cpu_index, default=None, help="pin the host to this CPU")
    p.add_argument("--dma-latency", action="store_true", help="hold /dev/cpu_dma_latency at 0")
    p.add_argument("--busload-limit", type=load_fraction, default=0.7,
                   help="refuse above this worst-case load (a fraction, at most 1)")
    add_console_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    # imported here, not at the top: `hil run --help` should not pay for them (python-can, numpy)
    from enps_drivers.bus import bus_settings, describe, open_bus
    from hil.host.tick import host_drivers
    from hil.report import write_report
    from hil.rundir import checkpoint_ticks, run_folder
    from hil.session.config import open_session
    from hil.session.realtime import host_receive_ids, run_host

    bus_cfg = bus_from_args(args)         # a conflict: exit 2 before anything is loaded
    settings = bus_settings(bus_cfg)
    session = open_session(args.ship, args.bench, args.host, args.cycle, args.scenario,
                           args.estimator, args.duration, mapping=args.mapping)
    out = run_folder(args.out, "run", session.cycle.name, args.overwrite)
    ids = host_receive_ids(host_drivers(session.settings))
    with open_bus(settings, receive_ids=ids) as bus, \
            console_from_args(args, out, settings, args.inject) as console:
        result, summary = run_host(session, bus, out, bus_spec=describe(settings),
                                   bitrate=settings.get("bitrate"),
                                   frames_format=args.format, inject=args.inject,
                                   realtime=not args.no_rt, cpu=args.cpu,
                                   dma_latency=args.dma_latency, busload_limit=args.busload_limit,
                                   console=console,
                                   checkpoint_every=checkpoint_ticks(session.settings,
                                                                     args.checkpoint_every))
    host = result.host
    print(f"hil run: report {write_report(out)}")
    if host.failed:
        print(f"hil: run ended {host.mode.name}: {host.reason or result.error}", file=sys.stderr)
        return 1
    print(f"hil run: ended {host.mode.name}: {host.reason}")
    return 0
