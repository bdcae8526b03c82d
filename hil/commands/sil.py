"""``hil sil``: host tick and software bench in lockstep, compared with the reference."""

from __future__ import annotations

import argparse
import time
from contextlib import nullcontext

from hil import compiled
from hil.cli import add_session_arguments, number
from hil.console.launch import add_console_arguments
from hil.errors import ConfigError, HilError
from hil.rundir import add_checkpoint_argument, add_out_arguments


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sil",
        description="Close the host tick (ship model + eq. 39) and the bench emulator (5-phase "
                    "drive, DC load, shaft) in one process, frame by frame through the codec; "
                    "compare the emulated shaft with the full-scale reference simulation.",
        epilog="example: hil sil --cycle maneuver_120s --scenario open_phase_1 --out runs/sil",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_session_arguments(p)
    p.add_argument("--delay", type=number(int, ge=0, le=50), default=0, metavar="TICKS",
                   help="extra feedback delay, ticks (loop-delay study; 0 to 50)")
    p.add_argument("--mechanical", action="store_true", help="ideal torque loops (fast)")
    p.add_argument("--trace", action="store_true",
                   help="also write frames.blf (and the host's checkpoints beside it)")
    add_checkpoint_argument(p)
    add_out_arguments(p, "sil")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--realtime", action="store_true",
                   help="pace the ticks at the host's rate (to watch and steer with --console)")
    add_console_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    # imported here, not at the top: `hil sil --help` should not pay for them
    from hil.manifest import started, write_manifest
    from hil.report import write_report
    from hil.rundir import create_run_folder, run_folder
    from hil.session.config import open_session

    session = open_session(args.ship, args.bench, args.host, args.cycle, args.scenario,
                           args.estimator, args.duration, args.mechanical, args.mapping)
    out = run_folder(args.out, "sil", session.cycle.name, args.overwrite)
    create_run_folder(out)
    start = started(session, "sil", frames_file="frames.blf" if args.trace else None)
    try:
        write_manifest(out, start)
    except OSError as exc:
        raise ConfigError(out, "--out", f"cannot write the run directory: {exc.strerror or exc}") from None
    result, wall, trace, checkpoints = sil_run(session, args, out)
    summary = write_outputs(result, session, out, wall, args, start, trace, checkpoints)
    if not args.no_figures:
        write_report(out)
    c, host = summary["comparison"], result.host
    print(f"sil {session.cycle.name} ({session.scenario.name}, "
          f"{session.settings.emulation.estimator} estimator): {result.ticks:,} ticks in {wall:.1f} s "
          f"({summary['real_time_factor']:.1f}× real time); ended {host.mode.name}"
          f"{': ' + host.reason if host.reason else ''}")
    if c["speed_max_diff_pct_rated"] is None:   # every file is written: say where it stopped
        raise HilError(f"sil {session.cycle.name}: the host recorded nothing in RUN to compare: "
                       f"it ended in {host.mode.name} after {result.ticks:,} ticks"
                       f"{' (' + host.reason + ')' if host.reason else ''}; its files are in {out}")
    print(f"shaft vs reference: max {c['speed_max_diff_pct_rated']:.3f} % of rated speed "
          f"(at {c['speed_max_diff_at_s']:.1f} s), rms {c['speed_rms_diff_pct_rated']:.3f} % → {out}")
    return 1 if host.failed else 0


def sil_run(session, args, out):
    # imported here, not at the top: `hil sil --help` should not pay for them
    from hil.bench.cia402_node import emulator_for
    from hil.console.launch import console_from_args
    from hil.host.checkpoint import CheckpointWriter
    from hil.host.scheduler import Scheduler
    from hil.host.signals import OperatorSignals
    from hil.host.tick import HostTick
    from hil.manifest import trace_record
    from hil.progress import progress_bar
    from hil.record import FrameRecorder
    from hil.rundir import checkpoint_ticks
    from hil.session.lockstep import run_sil

    settings = session.settings
    if session.scenario.detected and not session.bench.electrical:
        raise ConfigError(session.scenario.name, "reconfiguration", "detected needs the electrical "
                          "bench model (the mechanical mode has no phase currents to detect "
                          "from): drop --mechanical or schedule the reconfiguration")
    host = HostTick(settings, session.plant, session.cycle, session.scenario, duration=args.duration,
                    receipts=args.trace)
    if host.harness is None and any(e.open_phases or e.close_phases or e.comm
                                    for e in session.scenario.events):
        raise ConfigError(args.scenario, "events", f"{settings.mapping.protocol.path.name} has no "
                                                   "fault-injection frame: a scenario's faults "
                                                   "cannot reach the emulator")
    emulator = emulator_for(settings.mapping, session.bench, settings.dt, accept_bench_ctrl=True,
                            detect_open_phases=session.scenario.detected)
    if settings.mapping is not None and settings.mapping.cia402 is not None:
        from enps_drivers.cia402_bringup import bring_up_in_process   # before the first tick
        host.bringup = bring_up_in_process(emulator, settings.mapping.cia402, settings.dt)
    # the longest a run can take: waiting for the controllers, settling, arming, the cycle,
    # stopping; then it has ended by itself, in SAFE or FAULT
    s = settings.supervisor
    limit = (s.start_timeout_ticks + s.settle_ticks + s.arm_ticks + s.stop_timeout_ticks
             + int(host.duration / settings.dt) + 100)
    recorder = FrameRecorder(out / "frames.blf") if args.trace else None
    checkpoints = CheckpointWriter(out, checkpoint_ticks(settings, args.checkpoint_every),
                                   recorder) if recorder is not None else None
    if args.console and not args.realtime:
        raise ConfigError("command line", "--console", "needs --realtime (a lockstep run "
                                                       "outruns any page)")
    pace = Scheduler(1.0 / settings.dt, spin=False).wait_next if args.realtime else None
    t0 = time.perf_counter()
    try:
        with OperatorSignals() as signals, \
                progress_bar(f"sil {session.cycle.name}", host.duration) as update, \
                (console_from_args(args, out, "virtual:sil", True) if args.realtime
                 else nullcontext()) as console:
            result = run_sil(host, emulator, limit, extra_delay=args.delay, recorder=recorder,
                             progress=update, signals=signals, console=console, pace=pace,
                             checkpoints=checkpoints)
    finally:
        if recorder is not None:
            recorder.close()
            checkpoints.close()
    return result, time.perf_counter() - t0, trace_record(recorder), \
        checkpoints.record() if checkpoints is not None else None


def write_outputs(result, session, out, wall, args, start: dict, trace=None,
                  checkpoints=None) -> dict:
    """signals.csv, the completed manifest and summary.json first, then the comparison with the
    reference (a simulation as long as the run) and the figures: a run interrupted while they
    are computed keeps what it ran."""
    # imported here, not at the top: `hil sil --help` should not pay for them
    from hil.compare import compare, reference_run
    from hil.figures import overlay_figure, time_figures
    from hil.manifest import finished, interruption, write_manifest
    from hil.results import write_json

    plant, cycle, scenario, settings = session.plant, session.cycle, session.scenario, session.settings
    table, host = result.signals, result.host
    table.write_csv(out / "signals.csv")
    write_manifest(out, finished(start, host, ticks=result.ticks, trace=trace,
                                 checkpoints=checkpoints))
    emu_cols = table.as_dict()
    running = emu_cols["mode"] == 2  # RUN
    cols_run = {k: v[running] for k, v in emu_cols.items()}
    # an interrupted run is compared over what it ran
    t_end = host.duration
    if interruption(host) and cols_run["t_s"].size:
        t_end = min(t_end, float(cols_run["t_s"][-1]))
    summary = {
        "command": "sil", "cycle": cycle.name, "scenario": scenario.name,
        "estimator": settings.emulation.estimator, "extra_delay_ticks": args.delay,
        "electrical": session.bench.electrical, "ticks": result.ticks, "wall_time_s": wall,
        "real_time_factor": result.ticks * settings.dt / wall if wall > 0 else None,
        "final_mode": result.host.mode.name, "reason": result.host.reason,
        "failed": result.host.failed, "k": settings.emulation.k,
        "guard_ticks": int(emu_cols["guard"].max()) if table.n else 0,
        "interrupted": interruption(host), "comparison": None, "peaks": table.peaks(),
        "host_events": result.host.events, "emulator_events": result.emulator.counts.log,
        "frame_counts": {v.name: n for v, n in result.host.drivers.receiver.counts.items()},
        # what ran from Cython copies (hil compile): the wall time depends on it
        "compiled_modules": sorted(n for n, copy in compiled.loaded().items() if copy),
    }
    write_json(out / "summary.json", summary)
    ref = reference_run(plant, cycle, settings, session.bench, duration=t_end)
    summary["comparison"] = compare(ref.as_dict(), cols_run, plant.propulsion.rated_speed_rpm,
                                    t_end=t_end)
    write_json(out / "summary.json", summary)
    if not args.no_figures:
        events = scenario.markers()
        time_figures(cols_run, out, torque_base=plant.rated_torque, title="sil", events=events)
        overlay_figure(ref.as_dict(), cols_run, out / "overlay_reference.png", plant.rated_torque,
                       events=events, title=f"sil {cycle.name} ({scenario.name}) against simulate")
    return summary
