"""Replay speed and playback timing, side by side in one run.

1. ``replay check`` of a 1 kHz trace against python-can's LogReader merely iterating the same
   file: real-time factor of check (target ≥ 100×) and check/LogReader throughput (target ≥ 1/3).
   The host tick alone (frames preloaded, HostTick.step only) is timed too, to show where the
   time goes.
2. ``replay play`` of the trace at 1× on a python-can ``virtual`` bus: timing error p50/p99/max
   (target p99 < 1 ms), sleeping only and then under SCHED_FIFO with a 200 µs spin (as
   ``hil replay play --rt``) when granted.

The trace is made with ``hil sil --mechanical --trace`` (default cycle, 600 s; ``--quick`` 20 s).
Part 1 runs ``--repeat`` times (LogReader, check and the host tick alternating, so a load change
on the machine hits all three) and prints medians; the ratio is the median of the per-round
ratios.

    .venv/bin/python -m hil.lab.bench_replay --quick
    .venv/bin/python -m hil.lab.bench_replay            # a 10-minute trace: ~25 min in all
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import can

from hil.cli import main as hil
from hil.host.rt import release, request_realtime
from hil.host.tick import HostTick
from hil.replay.pacer import Pacer
from hil.replay.check import check
from hil.replay.play import play
from hil.replay.runinfo import run_info
from hil.replay.ticks import Wire


def make_trace(out: Path, duration: float, cycle: str) -> Path:
    code = hil(["sil", "--cycle", cycle, "--mechanical", "--trace", "--duration", str(duration),
                "--out", str(out), "--no-figures"])
    if code != 0:
        sys.exit(f"sil failed ({code})")
    return out / "frames.blf"


def logreader_pass(path: Path) -> tuple[int, float]:
    t0 = time.perf_counter()
    n = 0
    for _ in can.LogReader(str(path)):
        n += 1
    return n, time.perf_counter() - t0


def host_only(path: Path) -> tuple[int, float]:
    """HostTick.step alone, on frames already in memory (recorded order)."""
    info = run_info(path)
    s = info.session
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=info.duration)
    wire = Wire()                     # the command frame and its Tick signal, from the DBC
    groups, rx = [], []
    for m in can.LogReader(str(path)):
        if m.is_rx:
            rx.append(m)
        elif m.arbitration_id == wire.cmd_id:
            groups.append((wire.command_tick(m), rx))
            rx = []
    k_prev, base = -1, 0
    t0 = time.perf_counter()
    for tick, drained in groups:
        if tick < k_prev:
            base += wire.tick_mod
        k_prev = tick
        host.step(base + tick, drained)
    return len(groups), time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 20 s trace")
    ap.add_argument("--duration", type=float, default=None, help="trace length, s (default 600)")
    ap.add_argument("--cycle", default="danish_seine")
    ap.add_argument("--trace", type=Path, default=None, help="use this trace (manifest beside it)")
    ap.add_argument("--no-rt", action="store_true", help="skip the SCHED_FIFO playback")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of part 1 (default 3)")
    ap.add_argument("--no-play", action="store_true", help="part 1 only")
    args = ap.parse_args(argv)
    duration = args.duration or (20.0 if args.quick else 600.0)
    with tempfile.TemporaryDirectory(prefix="bench-replay-") as tmp:
        path = args.trace or make_trace(Path(tmp) / "run", duration, args.cycle)
        size = path.stat().st_size
        print(f"trace {path.name}: {size / 1e6:.1f} MB")

        readers, checks, hosts, identical = [], [], [], True
        for _ in range(max(1, args.repeat)):
            n, t = logreader_pass(path)
            readers.append(t)
            res = check(path)
            checks.append(res.wall_s)
            identical = identical and res.identical
            ticks, t = host_only(path)
            hosts.append(t)
        t_reader, t_check, t_host = map(statistics.median, (readers, checks, hosts))
        ratio = statistics.median(r / c for r, c in zip(readers, checks))
        trace_s = res.trace_s
        print(f"\n1. check vs LogReader ({n:,} frames, {ticks:,} ticks, {trace_s:.0f} s of trace; "
              f"median of {len(checks)} rounds, load average {os.getloadavg()[0]:.2f})")
        print(f"   LogReader iteration   {t_reader:7.2f} s   {n / t_reader:10,.0f} frames/s")
        print(f"   replay check          {t_check:7.2f} s   {n / t_check:10,.0f} frames/s   "
              f"{'identical' if identical else 'DIFFERENT'}")
        print(f"   HostTick.step alone   {t_host:7.2f} s   {t_host / ticks * 1e6:8.1f} µs/tick")
        print(f"   check real-time factor      {trace_s / t_check:8.1f}×   (target ≥ 100×)")
        print(f"   check / LogReader speed     {ratio:8.3f}    (target ≥ 0.333)")
        print(f"   HostTick.step share of check {t_host / t_check:7.1%}")

        if args.no_play:
            return 0
        print(f"\n2. play at 1x on a virtual bus (target p99 < 1000 µs)")
        for label, priority in (("sleep only", 0), ("SCHED_FIFO + 200 µs spin", 80)):
            if priority and args.no_rt:
                continue
            with can.Bus(interface="virtual", channel="bench-replay") as bus:
                grants = request_realtime(priority=priority, lock_memory=bool(priority))
                if priority and not grants.fifo:
                    release(grants)
                    print(f"   {label}: not granted ({grants.fifo_why})")
                    continue
                try:
                    t0 = time.perf_counter()
                    pres = play(path, bus, pacer=Pacer(1.0, spin_ns=200_000 if grants.fifo else 0))
                    wall = time.perf_counter() - t0
                finally:
                    release(grants)
            e = pres.timing.error
            print(f"   {label:26s} {pres.sent:,} frames in {wall:.1f} s; timing error µs: "
                  f"p50 {e.p50 / 1e3:.1f}  p99 {e.p99 / 1e3:.1f}  p99.9 {e.p999 / 1e3:.1f}  "
                  f"max {e.max / 1e3:.1f};  p99 / 1 ms = {e.p99 / 1e6:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
