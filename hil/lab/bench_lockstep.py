"""``hil sil``'s real-time factor with the electrical bench model on maneuver_120s (target
≥ 5×), and what the bench emulator and the host tick each cost per 1 ms tick (the CPU share
``hil bench`` and ``hil run`` will need at 1 kHz).

Both are measured on the pieces ``hil sil`` is built from (open_session → HostTick + Emulator →
run_sil), the first run untouched, the second with each call timed. hil.lab.benchmarks puts
them in its table; alone:

    .venv/bin/python -m hil.lab.bench_lockstep [--quick]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hil.bench.emulator import Emulator
from hil.host.tick import HostTick
from hil.host.timing import nearest_rank
from hil.lab._rows import Row, Skipped, text_table
from hil.session.config import open_session
from hil.session.lockstep import run_sil

CYCLE = "maneuver_120s"
QUICK_S = 15.0       # simulated seconds in --quick
TARGET_RTF = 5.0     # target: hil sil with the electrical model at least 5× real time


def _pieces(duration):
    session = open_session(cycle=CYCLE, duration=duration)
    s = session.settings
    host = HostTick(s, session.plant, session.cycle, session.scenario, duration=duration)
    emulator = Emulator(session.bench, s.dt, accept_bench_ctrl=True)
    return session, host, emulator, int((host.duration + 30.0) / s.dt)


def real_time_factor(duration):
    session, host, emulator, limit = _pieces(duration)
    t0, c0 = time.perf_counter(), time.process_time()
    result = run_sil(host, emulator, limit)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    simulated = result.ticks * session.settings.dt
    return simulated / wall, simulated / cpu, session.bench.electrical


def per_tick_costs(duration) -> tuple[np.ndarray, np.ndarray, float]:
    """CPU ns per tick spent in HostTick.step and in Emulator.handle (all frames of that tick).

    Thread CPU time, not wall time: on a shared VM a wall-clock p99 is mostly the time slices of
    other processes (4 ms preemptions at load 4 on 2 vCPUs), not the cost of the call."""
    session, host, emulator, limit = _pieces(duration)
    host_ns = np.zeros(limit, dtype=np.int64)
    emu_ns = np.zeros(limit, dtype=np.int64)
    clock = time.thread_time_ns
    step, handle = host.step, emulator.handle

    def timed_step(k, frames):
        t0 = clock()
        out = step(k, frames)
        host_ns[k] += clock() - t0
        return out

    def timed_handle(msg, k):
        t0 = clock()
        out = handle(msg, k)
        emu_ns[k] += clock() - t0
        return out

    host.step, emulator.handle = timed_step, timed_handle   # instance attributes: this run only
    result = run_sil(host, emulator, limit)
    n = result.ticks
    return host_ns[:n], emu_ns[:n], session.settings.dt


def measure(quick: bool, work: Path) -> list[Row | Skipped]:
    duration = QUICK_S if quick else None
    rtf, rtf_cpu, electrical = real_time_factor(duration)
    label = f"{CYCLE}{f' (first {QUICK_S:g} s)' if quick else ''}"
    model = "electrical" if electrical else "mechanical"
    rows: list[Row | Skipped] = [
        Row(f"hil sil {label}, {model} bench, real-time factor (target ≥ 5×)", rtf, "×",
            "target", TARGET_RTF, source="hil.lab.bench_lockstep (hil.session.lockstep.run_sil)"),
        # on a shared VM the wall clock also counts other processes' time slices
        Row(f"hil sil {label}, the same on process CPU time", rtf_cpu, "×", "target", TARGET_RTF,
            source="hil.lab.bench_lockstep (time.process_time)")]
    host_ns, emu_ns, dt = per_tick_costs(duration)
    tick_us = dt * 1e6
    for name, ns in (("bench emulator per HOST_CMD", emu_ns), ("host tick", host_ns)):
        v = np.sort(ns[ns > 0]) / 1e3
        src = "hil.lab.bench_lockstep (thread CPU time)"
        rows.append(Row(f"{name}, CPU mean per 1 ms tick (= CPU share at 1 kHz)", float(v.mean()),
                        "µs", "tick", tick_us, source=src))
        rows.append(Row(f"{name}, CPU p99 per tick", float(nearest_rank(v, 99)), "µs", "tick",
                        tick_us, source=src))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"the first {QUICK_S:g} s of the cycle")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-lockstep-") as work:
        got = measure(args.quick, Path(work))
    print(text_table([r for r in got if isinstance(r, Row)]))
    for r in got:
        if isinstance(r, Skipped):
            print(f"skipped: {r.what}: {r.why}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
