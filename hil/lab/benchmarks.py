#!/usr/bin/env python3
"""Every benchmark of the project in one run, one table: what, figure, anchor figure, ratio.

    .venv/bin/python tools/bench/run.py [--quick] [--out DIR] [--only NAME ...]

Each figure stands beside an anchor measured in the same run on the same machine (cyclictest,
cantools, the 1 ms tick, an empty Python loop) or beside its target, so the ratio says more than
the figure on a shared, noisy VM. Runs: scheduler lateness vs cyclictest (tools/bench_timing.py,
needs root for SCHED_FIFO), codec vs cantools (tools/bench_codec.py), hil simulate
(tools/bench_simulate.py), bench model per tick (tools/bench_model_speed.py), replay check vs
python-can's LogReader (tools/bench_replay.py, when present), and hil sil's real-time factor plus
the emulator's and host tick's cost per 1 ms tick (tools/bench/lockstep.py). --quick shortens
every one for CI (about 1.5 min); the full run takes about 5.5 min on 2 cores. Writes
DIR/bench.md and DIR/bench.json (default runs/bench).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(1, str(HERE.parents[1]))

import lockstep  # noqa: E402
import scripts  # noqa: E402
from rows import Row, Skipped, markdown_table, text_table  # noqa: E402

BENCHMARKS = {
    "timing": scripts.timing,
    "codec": scripts.codec,
    "simulate": scripts.simulate,
    "model": scripts.model_speed,
    "replay": scripts.replay,
    "sil": lockstep.measure,
}


def machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"node": platform.node(), "cpus": os.cpu_count(), "cpu": cpu,
            "kernel": platform.release(), "python": platform.python_version(),
            "loadavg_1min": round(os.getloadavg()[0], 2),
            "root": os.geteuid() == 0 if hasattr(os, "geteuid") else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--quick", action="store_true", help="CI-scale durations (about 1.5 min)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench"), help="where bench.md/json go")
    ap.add_argument("--only", nargs="+", choices=list(BENCHMARKS), help="run only these")
    args = ap.parse_args(argv)
    names = args.only or list(BENCHMARKS)
    rows: list[Row] = []
    skipped: list[Skipped] = []
    seconds: dict[str, float] = {}
    started = time.strftime("%Y-%m-%d %H:%M")
    load_before = round(os.getloadavg()[0], 2)
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as work:
        for name in names:
            print(f"bench: {name} ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            try:
                got = BENCHMARKS[name](args.quick, Path(work))
            except Exception as exc:   # one broken benchmark must not hide the others
                traceback.print_exc(file=sys.stderr)
                got = [Skipped(name, f"failed: {type(exc).__name__}: {exc}")]
            seconds[name] = time.perf_counter() - t0
            rows += [r for r in got if isinstance(r, Row)]
            skipped += [r for r in got if isinstance(r, Skipped)]
    m = machine()
    mode = "quick" if args.quick else "full"
    header = (f"{started}, {mode} mode, {m['node']}: {m['cpus']} vCPUs "
              f"({m['cpu']}), Linux {m['kernel']}, Python {m['python']}; load average "
              f"{load_before:g} before, {m['loadavg_1min']:g} after; "
              f"{sum(seconds.values()):.0f} s in all")
    args.out.mkdir(parents=True, exist_ok=True)
    md = [f"Measured {header}.", "", markdown_table(rows)]
    md += [""] + [f"- skipped: {s.what}: {s.why}" for s in skipped] if skipped else []
    (args.out / "bench.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    (args.out / "bench.json").write_text(json.dumps({
        "date": started, "loadavg_1min_before": load_before, "mode": mode, "machine": m,
        "seconds": seconds, "rows": [r.as_dict() for r in rows],
        "skipped": [vars(s) for s in skipped]}, indent=1) + "\n", encoding="utf-8")
    print(header)
    print(text_table(rows))
    for s in skipped:
        print(f"skipped: {s.what}: {s.why}")
    sys.stdout.flush()
    print(f"→ {args.out / 'bench.md'}, {args.out / 'bench.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
