"""One real-time host run, start to finish: build the host tick of a session, run it on a bus,
write the run directory (manifest.json before the first tick, then frames, signals.csv,
timing.csv as it runs, summary.json and the completed manifest at the end) and say how it went.
Shared by ``hil run`` and ``hil demo``."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import can
import numpy as np

from enps_drivers.busload import check_bus_load
from hil.errors import ConfigError
from hil.host.runtime import HostRuntime, RunResult
from hil.host.tick import HostTick
from hil.manifest import finished, started, write_manifest
from hil.results import read_csv, write_json
from hil.rundir import create_run_folder
from hil.session.config import Session
from hil.units import m_s_to_kt, rad_s_to_rpm


def host_receive_ids(drivers) -> list[int]:
    """The feedback frame IDs the host consumes (its receive filter)."""
    if hasattr(drivers, "receive_ids"):         # enps_drivers.cia402: the CANopen frames as well
        return drivers.receive_ids
    names = dict.fromkeys(drivers.drive.frames + drivers.load.frames)
    return [drivers.codec[name].frame_id for name in names]


def run_host(session: Session, bus: can.BusABC, out: Path, *, bus_spec: str, bitrate: int | None,
             frames_format: str = "blf", inject: bool = False, realtime: bool = True,
             cpu: int | None = None, dma_latency: bool = False, busload_limit: float = 0.7,
             status: bool = True, peer=None, command: str = "run",
             console=None, checkpoint_every: int | None = None) -> tuple[RunResult, dict]:
    load = check_bus_load(1.0 / session.settings.dt, bitrate, busload_limit,
                          mapping=session.settings.mapping)
    create_run_folder(out)
    host = HostTick(session.settings, session.plant, session.cycle, session.scenario,
                    inject=inject, duration=session.options.get("duration"))
    runtime = HostRuntime(host, bus, out, frames_format, realtime=realtime, cpu=cpu,
                          dma_latency=dma_latency, peer=peer, console=console,
                          checkpoint_every=checkpoint_every,
                          status=_status_line if status and sys.stderr.isatty() else None)
    start = started(session, command, inject=inject, bus=bus_spec,
                    frames_file=runtime.frames_path.name)
    mapping = session.settings.mapping
    if mapping is not None and mapping.cia402 is not None:   # before the first tick: SDO, NMT
        from enps_drivers.cia402_bringup import bring_up_on_bus
        host.bringup = start["cia402"] = bring_up_on_bus(bus, mapping.cia402, session.settings.dt)
    try:
        write_manifest(out, start)
    except OSError as exc:      # nothing has been sent yet: a user's mistake, not a bench fault
        raise ConfigError(out, "--out", f"cannot write the run directory: {exc.strerror or exc}") from None
    print(f"hil run: {session.cycle.name} ({session.scenario.name}) on {bus_spec} at "
          f"{1 / session.settings.dt:g} Hz; bus load {100 * load.load:.1f} % worst case", flush=True)
    t0 = time.perf_counter()
    try:
        result = runtime.run()
    finally:
        if status and sys.stderr.isatty():
            print(file=sys.stderr)
    stats = result.scheduler.stats()
    response = result.response.stats()
    counts = {v.name: n for v, n in host.drivers.receiver.counts.items()}
    summary = {
        "command": command, "bus": bus_spec, "wall_time_s": time.perf_counter() - t0,
        "real_time_factor": result.counts.ticks * session.settings.dt / (time.perf_counter() - t0), "cycle": session.cycle.name,
        "scenario": session.scenario.name, "estimator": session.settings.emulation.estimator,
        "ticks": result.counts.ticks, "final_mode": host.mode.name, "reason": host.reason,
        "failed": host.failed, "error": result.error, "realtime": str(result.grants),
        "scheduler": {"missed_deadlines": stats.missed, "stalls": stats.stalls,
                      "overruns": stats.overruns, "spinning": stats.spinning,
                      "lateness_us": _us(stats.lateness), "compute_us": _us(stats.compute),
                      "response_us": _us(response)},
        "counts": vars(result.counts), "frame_counts": counts,
        "bus_load": load.load, "host_events": host.events,
    }
    signals = out / "signals.csv"
    if signals.stat().st_size > 0:
        cols = read_csv(signals)
        summary["peaks"] = {c: float(np.nanmax(np.abs(v))) for c, v in cols.items()
                            if v.size and c != "t_s" and not np.isnan(v).all()}
    write_json(out / "summary.json", summary)
    write_manifest(out, finished(start, host, ticks=result.counts.ticks, trace=result.trace,
                                 checkpoints=result.checkpoints,
                                 realtime=str(result.grants), frame_counts=counts))
    for line in stats.lines():
        print(line)
    print(f"  of which to the commands on the bus µs: p50 {response.us('p50'):.0f}  "
          f"p99 {response.us('p99'):.0f}  max {response.us('max'):.0f}")
    print(f"  realtime: {result.grants}")
    bad = {k: v for k, v in counts.items() if v and k != "GOOD"}
    print(f"  frames: sent {result.counts.sent:,}, received {result.counts.drained:,}, "
          f"good {counts.get('GOOD', 0):,}, rejected {bad or 'none'} → {out}")
    return result, summary


def _us(s) -> dict:
    return {"p50": s.p50 / 1e3, "p99": s.p99 / 1e3, "p99.9": s.p999 / 1e3, "max": s.max / 1e3,
            "count": s.count}


def _status_line(host: HostTick, counts, n: int) -> None:
    fb = host.drivers.feedback(n)
    w = fb.drive.speed or 0.0
    print(f"\r  {host.mode.name:8s} t={n * host.s.dt:7.2f} s  shaft {rad_s_to_rpm(w):7.1f} rpm  "
          f"ship {m_s_to_kt(host.vs):5.2f} kt  TL {host.emu.tl:6.3f} N·m  frames {counts.drained:,}",
          end="", file=sys.stderr, flush=True)
