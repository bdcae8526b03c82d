"""Cost of one host tick of the bench model, healthy and faulted, against an empty loop.

Prints the median µs per 1 ms tick and the CPU fraction that is at 1 kHz for: the electrical
model healthy (rated speed, rated load), one phase open with the healthy strategy, one phase
open reconfigured (FTC), two phases open reconfigured, and the mechanical-only option — side by
side with an empty Python loop of the same tick count as the anchor (this machine's speed).
Usage: python -m hil.lab.bench_model_speed [--ticks 3000]
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import statistics
import sys
import time

from hil.bench.model import BenchCommand, BenchModel
from hil.bench.profile import load_bench


def settle(model: BenchModel, cmd: BenchCommand, mask: int):
    """The model's state at ``cmd``'s operating point with the phases of ``mask`` open."""
    s = model.reset()
    warm = dataclasses.replace(cmd, ftc_enable=False)
    for _ in range(1500):                    # reach the operating point healthy
        s, _ = model.step(s, warm)
    for _ in range(300):                     # then the fault (and reconfiguration) settles
        s, _ = model.step(s, cmd, mask)
    return s


def _time_ticks(model: BenchModel, cmd: BenchCommand, mask: int, ticks: int) -> list[float]:
    s = settle(model, cmd, mask)
    out = []
    clock = time.perf_counter
    for _ in range(ticks):
        t0 = clock()
        s, _ = model.step(s, cmd, mask)
        out.append(clock() - t0)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--profile", default=None)
    args = ap.parse_args(argv)
    p = load_bench(args.profile)
    dt = 1e-3
    w, tn = p.pmsm.omega_rated, p.pmsm.torque_rated
    elec = BenchModel(p, dt)
    mech = BenchModel(dataclasses.replace(p, electrical=False), dt)
    run = BenchCommand(speed_ref=w, tl_ref=tn, drive_enable=True, load_enable=True)
    derated = BenchCommand(speed_ref=0.8 * w, tl_ref=1.4, drive_enable=True, load_enable=True,
                           ftc_enable=True)
    cases = [
        ("electrical, healthy (rated)", elec, run, 0),
        ("electrical, phase a open, healthy strategy", elec,
         dataclasses.replace(derated, ftc_enable=False), 1),
        ("electrical, phase a open, reconfigured", elec, derated, 1),
        ("electrical, phases a+c open, reconfigured", elec, derated, 5),
        ("mechanical only (ideal torque loops)", mech, run, 0),
    ]
    gc.collect()
    gc.disable()
    try:
        t0 = time.perf_counter()
        for _ in range(args.ticks):
            pass
        empty = (time.perf_counter() - t0) / args.ticks
        rows = [(name, statistics.median(_time_ticks(m, c, mask, args.ticks)))
                for name, m, c, mask in cases]
    finally:
        gc.enable()
    print(f"bench model, {elec.substeps} substeps per {dt * 1e3:g} ms tick "
          f"({elec.sub_rate_hz / 1e3:g} kHz), {args.ticks} ticks each, median\n")
    print("| case | µs per tick | CPU at 1 kHz | × empty loop iteration |")
    print("| --- | --- | --- | --- |")
    for name, t in rows:
        print(f"| {name} | {t * 1e6:.1f} | {t / dt:.1%} | {t / empty:.0f} |")
    print(f"| empty Python loop (anchor) | {empty * 1e6:.3f} | {empty / dt:.3%} | 1 |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
