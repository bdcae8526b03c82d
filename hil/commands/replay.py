"""``hil replay check|play|live|export``: re-simulate a logged trace, put it on a bus, drive a
live plant with it, or decode it. The work is in :mod:`hil.replay`."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli import add_bus_arguments, number

# a thousandth to a thousand times the recorded pace
playback_speed = number(ge=0.001, le=1000)

EPILOG = """examples:
  hil replay check runs/sil/frames.blf
  hil replay check runs/sil/ --from 3000          (from its checkpoint at or before 3000 s)
  hil replay check runs/sil/ --workers 2          (in segments, on a Dask LocalCluster)
  hil replay check runs/*/                        (a library of runs: one table)
  hil replay check bus.log --manifest runs/sil/manifest.json --ship profiles/ship.yaml
  hil replay play runs/sil/frames.blf --bus virtual:bench --speed 2 --window 10:20 --sender HOST
  hil replay live runs/sil/frames.blf                (in-process emulator)
  hil replay live runs/sil/frames.blf --bus socketcan:vcan0
  hil replay export runs/sil/frames.blf --to frames.csv
exit status: check 0 identical, 1 different, 3 incomplete trace, 4 the trace cannot decide
  the host's inputs (at the tick named); live 0 no divergence, 1 diverged; 2 bad input"""


def add_parser(sub) -> None:
    p = sub.add_parser("replay",
                       description=__doc__, epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)

    c = verbs.add_parser("check", help="re-run the host tick on the trace; compare every frame",
                         epilog="example: hil replay check runs/sil/frames.blf",
                         description="Rebuild the host from the run's manifest, feed it the "
                                     "frames it drained and compare each recomputed frame with "
                                     "the recorded one. Exit 0 identical, 1 different, 2 bad "
                                     "input, 3 the trace is not the whole run (cut short, "
                                     "unreadable tail, bad timestamp, files of two runs), "
                                     "4 the trace cannot decide the host's inputs.")
    c.add_argument("trace", type=Path, nargs="+",
                   help="trace file (.blf, .asc, .log, .csv, ... or .gz) or run folder; several: "
                        "a library, checked on one cluster into one table")
    c.add_argument("--manifest", type=Path, default=None,
                   help="run manifest (default: manifest.json beside the trace)")
    c.add_argument("--from", dest="from_s", type=number(unit="s", ge=0, le=864_000), default=None,
                   metavar="T", help="start at the run's last checkpoint at or before T seconds "
                                     "(the ticks before it are not checked)")
    c.add_argument("--workers", type=number(int, ge=1, le=256), default=None, metavar="N",
                   help="check in segments cut at the run's checkpoints, on a Dask LocalCluster "
                        "of N processes (one process in turn without Dask); the result is the "
                        "sequential check's")
    c.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="the segments on this Dask scheduler instead")
    c.add_argument("--allow-partial", action="store_true",
                   help="check an incomplete trace as far as it goes and say how much that was "
                        "(exit 0/1 on that part)")
    c.add_argument("--order", choices=("auto", "recorded", "bus"), default="auto",
                   help="recorded: the host's own log (direction kept); bus: a recorder's log "
                        "(direction from the DBC, drains from the host's receipts); auto: guess")
    for kind in ("ship", "bench", "host", "cycle", "scenario"):
        c.add_argument(f"--{kind}", default=None,
                       help=f"use this {kind} profile (name or path) instead of the recorded one")
    c.add_argument("--mapping", metavar="FILE", default=None,
                   help="driver mapping (YAML) to replay with instead of the recorded one "
                        "(the run's own is in its manifest; another one differs: exit 1)")
    c.set_defaults(func=run_check)

    pl = verbs.add_parser("play", help="send the trace on a bus with its original timing",
                          epilog="example: hil replay play frames.blf --bus virtual:bench --loop 3")
    _trace_args(pl, manifest=False)
    add_bus_arguments(pl)
    _play_args(pl)
    pl.set_defaults(func=run_play)

    lv = verbs.add_parser("live", help="drive a live plant with the recorded commands; compare "
                                       "its feedback with the recorded feedback",
                          epilog="example: hil replay live frames.blf --bus socketcan:vcan0")
    _trace_args(lv)
    add_bus_arguments(lv, omitted="the in-process emulator (python-can's configuration is not read: "
                                    "a bus is used only when named here)")
    lv.add_argument("--bench", default=None,
                    help="in-process emulator: bench profile instead of the recorded one")
    lv.add_argument("--speed", type=playback_speed, default=1.0, help="over a bus: playback speed")
    lv.add_argument("--tol-speed", type=number(unit="rpm", ge=0, le=3000), default=0.0, metavar="RPM",
                    help="speed difference counted as divergence (default: any)")
    lv.add_argument("--tol-torque", type=number(unit="N·m", ge=0, le=1000), default=0.0, metavar="NM",
                    help="torque difference counted as divergence (default: any)")
    lv.set_defaults(func=run_live)

    ex = verbs.add_parser("export", help="decode the trace by the DBC into CSV or MF4",
                          epilog="example: hil replay export frames.blf --to frames.mf4")
    ex.add_argument("trace", type=Path, help="trace file (.blf, .asc, .log, .csv, ... or .gz)")
    ex.add_argument("--to", type=Path, required=True, metavar="FILE",
                    help="FILE.csv (one row per frame) or FILE.mf4 (ASAM MDF4, via asammdf)")
    ex.set_defaults(func=run_export)


def _trace_args(p, manifest: bool = True) -> None:
    p.add_argument("trace", type=Path, help="trace file (.blf, .asc, .log, .csv, ... or .gz)")
    if manifest:
        p.add_argument("--manifest", type=Path, default=None,
                       help="run manifest (default: manifest.json beside the trace)")


def _play_args(p) -> None:
    p.add_argument("--speed", type=playback_speed, default=1.0,
                   help="playback speed factor (default 1, 0.001 to 1000)")
    p.add_argument("--loop", type=number(int, ge=1, le=1_000_000), default=1, metavar="N",
                   help="play N times")
    p.add_argument("--window", default=None, metavar="START:END",
                   help="seconds from the trace's first frame (either side may be empty)")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--only", default=None, metavar="IDS", help="IDs or frame names, comma-separated")
    who.add_argument("--exclude", default=None, metavar="IDS", help="IDs or frame names to leave out")
    who.add_argument("--sender", default=None, metavar="NODE", help="only frames this DBC node sends")
    p.add_argument("--remap", action="append", default=[], metavar="OLD=NEW",
                   help="send frame ID OLD as NEW (repeatable)")
    p.add_argument("--rt", action="store_true",
                   help="ask for SCHED_FIFO and mlockall, and spin the last 200 µs before each "
                        "frame when granted (the gc is frozen and timer slack cut either way)")


def _progress(label: str, trace: Path):
    from hil.replay.progress import trace_progress  # rich: only for a replay that runs

    size = trace.stat().st_size if trace.is_file() else 0
    return trace_progress(label, size)


def run_check(args) -> int:
    import sys

    from hil.errors import ConfigError
    from hil.replay.library import check_library, table, trace_in
    overrides = {k: getattr(args, k) for k in ("ship", "bench", "host", "cycle", "scenario",
                                               "mapping")}
    say = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    if len(args.trace) > 1:
        for opt, given in (("--manifest", args.manifest), ("--from", args.from_s)):
            if given is not None:
                raise ConfigError("command line", opt, "names one run: give one trace")
        rows = check_library(args.trace, overrides, args.order, args.allow_partial,
                             args.workers, args.scheduler, say)
        print("\n".join(table(rows)))
        return max(r.status for r in rows)
    trace = trace_in(args.trace[0])
    if args.from_s is not None and (args.workers or args.scheduler):
        raise ConfigError("command line", "--from", "checks one segment: not with --workers")
    if args.workers or args.scheduler:
        from hil.replay.segments import check_segments
        res = check_segments(trace, args.manifest, overrides, args.order, args.allow_partial,
                             args.workers, args.scheduler, say)
    else:
        with _progress("replay check", trace) as update:
            if args.from_s is not None:
                from hil.replay.segments import from_time
                res = from_time(trace, args.from_s, args.manifest, overrides, args.order,
                                update, args.allow_partial)
            else:
                from hil.replay.check import check
                res = check(trace, args.manifest, overrides, args.order, progress=update,
                            allow_partial=args.allow_partial)
    print("\n".join(res.lines()))
    return res.status


def _selection(args):
    from enps_drivers.dbc import load_protocol
    from hil.replay.select import Selection, parse_ids, parse_remap, parse_window, sender_ids
    protocol = load_protocol()
    sel = Selection(remap=parse_remap(args.remap))
    if args.window:
        sel.window = parse_window(args.window)
    if args.only:
        sel.only = parse_ids(args.only, protocol, "--only")
    if args.exclude:
        sel.exclude = parse_ids(args.exclude, protocol, "--exclude")
    if args.sender:
        sel.only = sender_ids(protocol, args.sender)
    return sel


def run_play(args) -> int:
    from enps_drivers.bus import bus_settings, open_bus
    from hil.cli import bus_from_args
    from hil.errors import ConfigError
    from hil.host.rt import release, request_realtime
    from hil.replay.pacer import Pacer
    from hil.replay.play import play
    from hil.replay.source import open_trace
    if not args.speed > 0 or args.loop < 1:
        raise ConfigError("--speed/--loop", None, "speed must be > 0 and loop at least 1")
    settings = bus_settings(bus_from_args(args))
    sel = _selection(args)
    open_trace(args.trace).close()          # a bad file fails before the bus is opened
    bus = open_bus(settings)
    grants = request_realtime(priority=80 if args.rt else 0, lock_memory=args.rt)
    pacer = Pacer(args.speed, spin_ns=200_000 if grants.fifo else 0)
    try:
        with _progress("replay play", args.trace) as update:
            res = play(args.trace, bus, args.speed, args.loop, sel, pacer=pacer, progress=update)
    finally:
        release(grants)
        bus.shutdown()
    _whole(args.trace, res.counts[0], f"sent the {res.sent:,} frames before it")
    print("\n".join(res.lines()))
    print(grants.line())
    return 0


def run_live(args) -> int:
    from enps_drivers.bus import open_bus
    from hil.cli import bus_from_args
    from hil.errors import ConfigError
    from hil.replay.pacer import Pacer
    from hil.replay.live import BusPlant, EmulatorPlant, emulator_for, live
    from hil.replay.ticks import Wire
    if not args.speed > 0 or not (args.tol_speed >= 0 and args.tol_torque >= 0):
        raise ConfigError("--speed/--tol-*", None, "speed must be > 0, tolerances >= 0")
    tol = {"drive speed": args.tol_speed, "drive torque": args.tol_torque,
           "load torque": args.tol_torque}
    wire = Wire()
    bus_cfg = bus_from_args(args)
    if bus_cfg.empty:
        plant, pacer, bus = EmulatorPlant(emulator_for(args.trace, args.manifest, args.bench)), \
            None, None
    else:
        bus = open_bus(bus_cfg, receive_ids=sorted(wire.echo))
        plant, pacer = BusPlant(bus, frozenset(wire.echo)), Pacer(args.speed)
    try:
        with _progress("replay live", args.trace) as update:
            res = live(args.trace, plant, wire, tol, pacer, progress=update)
    finally:
        if bus is not None:
            bus.shutdown()
    _whole(args.trace, res.counts, f"drove the plant for the {res.ticks:,} ticks before it")
    print("\n".join(res.lines()))
    return 1 if res.diverged else 0


def run_export(args) -> int:
    from hil.replay.export import export
    with _progress("replay export", args.trace) as update:
        res = export(args.trace, args.to, progress=update)
    _whole(args.trace, res.counts, f"{args.to} holds the {res.frames:,} frames before it")
    print("\n".join(res.lines()))
    return 0


def _whole(trace: Path, counts, done: str) -> None:
    """play, live and export fail on a trace that is not whole, saying what they did with the
    part before the fault (check has its own verdict for that: exit 3)."""
    from hil.errors import TraceError
    if counts.incomplete:
        raise TraceError(f"{trace}: incomplete: {counts.incomplete}; {done}")


