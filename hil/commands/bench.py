"""``hil bench``: the software bench emulator on a CAN bus."""

from __future__ import annotations

import argparse
import sys

from hil.cli import add_bus_arguments, add_mapping_argument, bus_from_args, cpu_index, number
from hil.cycles import MAX_CYCLE_S
from hil.host.config import HostFile, load_host_file, mapping_path
from hil.profiles import resolve


# A watchdog slower than a second leaves the shaft driven that long by a host that has died.
MAX_WATCHDOG_MS = 1000.0


def add_parser(sub) -> None:
    p = sub.add_parser(
        "bench",
        description="Stand in for the bench's drive controller and DC-load controller: answer "
                    "every HOST_CMD with DRIVE_FB/LOAD_FB (DRIVE_FB2 every 10th) from the bench "
                    "model, obey ESTOP, zero torque when the commands stop.",
        epilog="example: hil bench --bus socketcan:vcan0 --accept-bench-ctrl",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(p)
    p.add_argument("--bench", default="bench", help="bench profile")
    p.add_argument("--host", default="host", help="host profile (for the tick rate)")
    p.add_argument("--rate", type=number(like=(HostFile, "rate_hz")), default=None,
                   help="tick rate, Hz, as the host profile's rate_hz allows (default: the host profile's)")
    p.add_argument("--scenario", default=None,
                   help="fault schedule (phases and comm faults), timed from the first enabled command")
    p.add_argument("--accept-bench-ctrl", action="store_true",
                   help="obey BENCH_CTRL fault injection from the bus (off: counted and ignored)")
    p.add_argument("--answer-protocol", type=number(int, ge=0, le=255), default=None, metavar="N",
                   help="answer VERSION_REQ with protocol N instead of the DBC's (shows a host's "
                        "bring-up check a controller speaking another protocol)")
    p.add_argument("--mechanical", action="store_true", help="ideal torque loops (fast)")
    add_mapping_argument(p, "the emulated controllers speak (the host's)")
    # 100 ms: long enough for this class of VM's scheduling stalls (tens of ms), short enough
    # that a dead host leaves no torque standing on a real shaft. Its bound keeps a large
    # number from switching it off: that takes --disable-watchdog, said out loud.
    watchdog = p.add_mutually_exclusive_group()
    watchdog.add_argument("--watchdog-ms", type=number(unit="ms", ge=1, le=MAX_WATCHDOG_MS),
                          default=100.0,
                          help=f"zero torque when no HOST_CMD came for this long "
                               f"(default 100 ms, at most {MAX_WATCHDOG_MS:g} ms)")
    watchdog.add_argument("--disable-watchdog", action="store_true",
                          help="keep the last torque however long the host is silent (a warning "
                               "is printed; never on a bench with a real shaft)")
    p.add_argument("--idle-exit", type=number(unit="s", gt=0, le=MAX_CYCLE_S), default=None,
                   metavar="S", help="exit after S seconds without any frame (a day at most)")
    p.add_argument("--no-rt", action="store_true", help="do not ask for SCHED_FIFO/mlockall")
    p.add_argument("--cpu", type=cpu_index, default=None,
                   help="pin the emulator to this CPU")
    p.set_defaults(func=run)


def run(args) -> int:
    from enps_drivers.bus import bus_settings, describe, open_bus
    from enps_drivers.dbc import load_protocol
    from enps_drivers.mapping import load_mapping
    from hil.bench.cia402_node import emulator_for, node_receive_ids
    from hil.bench.process import serve
    from hil.bench.profile import load_bench
    from hil.host.rt import release, request_realtime
    from hil.scenario import NO_FAULTS, load_scenario

    settings = bus_settings(bus_from_args(args))
    bench = load_bench(resolve(args.bench, ""))
    if args.mechanical:
        from dataclasses import replace
        bench = replace(bench, electrical=False)
    rate = args.rate if args.rate is not None else load_host_file(args.host).rate_hz
    dt = 1.0 / rate
    scenario = load_scenario(args.scenario) if args.scenario else NO_FAULTS
    mapping = load_mapping(mapping_path(args.mapping, resolve(args.host, "")))
    emulator = emulator_for(mapping, bench, dt, accept_bench_ctrl=args.accept_bench_ctrl,
                            protocol_version=args.answer_protocol)
    emulator.model.warm_up()            # before "on": the first command must not wait for it
    node = emulator.node
    consumed = [node.codec[name].frame_id for name in node.consumes]
    if mapping.cia402 is not None:      # the DC load as a CiA 402 node (docs/design/cia402.md)
        consumed += node_receive_ids(mapping.cia402)
    # it blocks on the bus between commands (no spinning), so SCHED_FIFO costs the host nothing
    # and keeps the answer within the tick when the machine is busy
    if args.disable_watchdog:
        print("hil bench: WARNING: watchdog disabled (--disable-watchdog): the last torque "
              "command stays applied however long the host is silent", file=sys.stderr, flush=True)
    grants = request_realtime(priority=70, cpu=args.cpu) if not args.no_rt \
        else request_realtime(priority=0, lock_memory=False)
    try:
        with open_bus(settings, receive_ids=consumed) as bus:
            print(f"hil bench: on {describe(settings)} at {rate:g} Hz, "
                  f"{'electrical' if bench.electrical else 'mechanical'} model, "
                  f"BENCH_CTRL {'accepted' if args.accept_bench_ctrl else 'ignored'}; {grants}",
                  flush=True)
            stats = serve(emulator, bus, dt, scenario,
                          watchdog_ticks=None if args.disable_watchdog
                          else max(1, int(args.watchdog_ms * 1e-3 / dt)),
                          idle_exit_s=args.idle_exit)
    finally:
        release(grants)
    c, node = emulator.counts, emulator.node.receiver.counts
    bad = {v.name: n for v, n in node.items() if n and v.name != "GOOD"}
    print(f"hil bench: stopped ({stats.reason}); {c.commands:,} commands answered, "
          f"{stats.sent:,} frames sent, ESTOP {c.estops}, "
          f"watchdog {'disabled' if args.disable_watchdog else c.watchdog_trips}, "
          f"BENCH_CTRL applied {c.bench_ctrl_applied} ignored {c.bench_ctrl_ignored} "
          f"refused {dict(c.bench_ctrl_refused) or 0}; "
          f"rejected frames: {bad or 'none'}", flush=True)
    for tick, text in c.log[-20:]:
        print(f"  tick {tick}: {text}", file=sys.stderr)
    if stats.failed:
        print(f"hil: bench stopped: {stats.reason}", file=sys.stderr)
        return 1
    return 0
