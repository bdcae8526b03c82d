"""HostTick.step alone, µs per tick: this tree and a baseline commit side by side in one run.

A lockstep SIL trace (``hil sil --mechanical --trace``) is grouped into host ticks once; each
worker process then feeds those recorded frames to a fresh ``HostTick`` tick by tick, timing
every ``step`` (median, p90, mean over several passes). Workers of the two trees alternate so a
load change on the machine hits both. Each worker also hashes every frame the host sends and
every signals row: equal digests mean the two trees send the same bits.

The baseline tree is ``git archive <rev>`` in a temporary directory, put first on PYTHONPATH
(the venv's editable install points at this tree). A worker runs this file by its path
(``python -P``, not ``-m hil.lab...``), so that its ``hil`` is the one PYTHONPATH names (a
baseline may have no ``hil.lab``); the file imports only the standard library until then.

    .venv/bin/python -m hil.lab.bench_host_tick                     # baseline HEAD, 20 s trace
    .venv/bin/python -m hil.lab.bench_host_tick --baseline f41f8e2   # before its 1.7x speed-up
    taskset -c 1 .venv/bin/python -m hil.lab.bench_host_tick        # on one quiet core
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]   # this tree


def make_trace(out: Path, duration: float, cycle: str) -> Path:
    """The same lockstep trace hil.lab.bench_replay measures (imported late: workers load this
    file with another tree's ``hil`` first on PYTHONPATH)."""
    from hil.lab.bench_replay import make_trace as replay_trace

    return replay_trace(out, duration, cycle)


def worker(trace: Path, passes: int) -> dict:
    """Time HostTick.step over ``trace`` (imports from whichever tree is first on PYTHONPATH)."""
    import can  # noqa: F401 (import cost outside the timing)

    import hil
    from hil.host.tick import HostTick
    from hil.replay.runinfo import run_info
    from hil.replay.source import open_trace
    from hil.replay.ticks import Wire, group_ticks

    info = run_info(trace)
    s = info.session
    wire = Wire()
    src = open_trace(trace)
    try:
        groups = [(g.k, g.drained) for g in group_ticks(iter(src), wire)]
    finally:
        src.close()
    # this tree gives the recorded tick inputs to step(); a baseline from before them
    # (no RunInfo.tick_inputs) took only stop requests, set on the host
    new_api = hasattr(info, "tick_inputs")
    inputs = info.tick_inputs() if new_api else {}
    stops = {} if new_api else info.stop_requests()
    clock = time.perf_counter_ns
    per_tick: list[float] = []
    digest = ""
    for _ in range(passes):
        host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=info.duration,
                        inject=info.manifest.get("options", {}).get("inject", True))
        h = hashlib.sha256()
        times = []
        for k, drained in groups:
            if new_api:
                ins = inputs.get(k, ())
                t0 = clock()
                out = host.step(k, drained, ins)
            else:
                if k in stops:
                    host.stop_request = stops[k]
                t0 = clock()
                out = host.step(k, drained)
            times.append(clock() - t0)
            for m in out.frames:
                h.update(m.arbitration_id.to_bytes(4, "little") + bytes(m.data))
            if out.row is not None:
                h.update(repr(out.row).encode())
        h.update(repr(host.events).encode())
        digest = h.hexdigest()
        per_tick += times
    return {"tree": str(Path(hil.__file__).resolve().parents[1]), "ticks": len(groups),
            "median_us": statistics.median(per_tick) / 1e3,
            "p90_us": statistics.quantiles(per_tick, n=10)[-1] / 1e3,
            "mean_us": statistics.fmean(per_tick) / 1e3, "digest": digest}


def export_tree(rev: str, into: Path) -> Path:
    """``git archive rev`` unpacked under ``into``."""
    tar = into / "tree.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(tar), rev], check=True)
    tree = into / "tree"
    with tarfile.open(tar) as t:
        t.extractall(tree, filter="data")
    return tree


def run_worker(tree: Path, trace: Path, passes: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, "-P", str(Path(__file__).resolve()), "--worker",
                           "--trace", str(trace), "--passes", str(passes)],
                          cwd=tree, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        sys.exit(f"worker in {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="HEAD", help="git revision to compare (default HEAD)")
    ap.add_argument("--duration", type=float, default=20.0, help="trace length, s (default 20)")
    ap.add_argument("--cycle", default="danish_seine")
    ap.add_argument("--trace", type=Path, default=None, help="use this trace (manifest beside it)")
    ap.add_argument("--rounds", type=int, default=6, help="worker pairs (default 6)")
    ap.add_argument("--passes", type=int, default=1, help="passes over the trace per worker")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.trace, args.passes)))
        return 0
    with tempfile.TemporaryDirectory(prefix="bench-host-tick-") as tmp:
        tmp = Path(tmp)
        trace = args.trace or make_trace(tmp / "run", args.duration, args.cycle)
        base = export_tree(args.baseline, tmp)
        trees = {f"baseline {args.baseline}": base, "this tree": ROOT}
        results: dict[str, list[dict]] = {name: [] for name in trees}
        for _ in range(args.rounds):
            for name, tree in trees.items():
                results[name].append(run_worker(tree, trace, args.passes))
        first = next(iter(results.values()))[0]
        print(f"HostTick.step on {trace.name}: {first['ticks']:,} ticks, {args.rounds} workers × "
              f"{args.passes} passes per tree, alternating")
        print("   per-tick figures are the median over the workers; 'best' is the lowest worker "
              "median\n   (the least disturbed by the rest of the machine)")
        print(f"   {'tree':24s} {'median µs':>10s} {'best µs':>8s} {'p90 µs':>8s} {'mean µs':>8s}"
              "   digest")
        medians, bests = {}, {}
        for name, rs in results.items():
            med = medians[name] = statistics.median(r["median_us"] for r in rs)
            best = bests[name] = min(r["median_us"] for r in rs)
            p90 = statistics.median(r["p90_us"] for r in rs)
            mean = statistics.median(r["mean_us"] for r in rs)
            print(f"   {name:24s} {med:10.2f} {best:8.2f} {p90:8.2f} {mean:8.2f}   "
                  f"{rs[0]['digest'][:16]}")
        digests = {r["digest"] for rs in results.values() for r in rs}
        (b, c), (bb, cb) = medians.values(), bests.values()
        print(f"   speed-up: median {b / c:.2f}×, best {bb / cb:.2f}×")
        print(f"   frames, rows and events: {'IDENTICAL' if len(digests) == 1 else 'DIFFERENT'}")
        return 0 if len(digests) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
