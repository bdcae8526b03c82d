"""Benchmark: `hil simulate` on the full danish_seine cycle (target: < 20 s wall on 2
cores). Prints the median wall time of N runs, the real-time factor and, as an anchor measured
in the same run, an empty Python loop of the same step count (the interpreter's floor).

usage: .venv/bin/python -m hil.lab.bench_simulate [--repeat 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from hil.cycles import load_cycle
from hil.ship.plant import load_plant
from hil.simulate import SimOptions, simulate


def measure(repeat: int) -> dict:
    plant, cycle, opts = load_plant(), load_cycle("danish_seine"), SimOptions()
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate(plant, cycle, opts)
        walls.append(time.perf_counter() - t0)
    steps = int(round(cycle.duration / opts.dt)) + 1
    t0 = time.perf_counter()
    for _ in range(steps):
        pass
    floor = time.perf_counter() - t0
    wall = statistics.median(walls)
    return {"what": "simulate danish_seine", "cycle_s": cycle.duration, "dt_s": opts.dt,
            "steps": steps, "wall_s_median": wall, "real_time_factor": cycle.duration / wall,
            "us_per_step": wall / steps * 1e6, "empty_loop_s": floor,
            "ratio_to_empty_loop": wall / floor, "target_wall_s": 20.0, "ratio_to_target": wall / 20.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    r = measure(args.repeat)
    print(f"simulate danish_seine: {r['wall_s_median']:.2f} s wall (median of runs) for "
          f"{r['cycle_s']:,.0f} s → {r['real_time_factor']:,.0f}× real time; {r['us_per_step']:.1f} µs/step")
    print(f"  anchor: empty loop of {r['steps']:,} steps {r['empty_loop_s']:.3f} s "
          f"(×{r['ratio_to_empty_loop']:.0f}); target 20 s (ratio {r['ratio_to_target']:.2f})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(r, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
