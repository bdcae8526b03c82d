"""What a study point costs and how the sweep scales: one study run in this process, then on a
LocalCluster of 1 and of 2 workers (each from an empty cache), then once more on the last
cache (nothing to compute). Prints each run's table digest and wall time, the speed-ups and
the cost per point, and writes them to docs/measurements/sweep.md.

Usage: python -m hil.lab.sweep_scaling [--study profiles/studies/fault-estimator-delay.yaml] [--write]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

from hil.sweep.runner import Cache, run_points
from hil.sweep.study import load_study
from hil.sweep.table import digest, rows

DOC = Path(__file__).resolve().parents[2] / "docs" / "measurements" / "sweep.md"


def timed_run(study, cache_dir: Path, workers: int) -> dict:
    computed = [0]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    results = run_points(study.points, Cache(cache_dir), workers=workers, dashboard=False,
                         on_result=lambda p, r, fresh: computed.__setitem__(0, computed[0] + fresh))
    wall = time.perf_counter() - t0
    table = rows(study, results)
    return {"workers": workers, "wall_s": wall, "digest": digest(table), "computed": computed[0],
            "failed": sum(bool(r["error"]) for r in table), "load": (load0 + os.getloadavg()[0]) / 2}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", type=Path, default=Path("profiles/studies/fault-estimator-delay.yaml"))
    ap.add_argument("--write", action="store_true", help=f"write {DOC}")
    args = ap.parse_args(argv)
    study = load_study(args.study)
    n = len(study.points)
    runs = []
    with tempfile.TemporaryDirectory(prefix="hil-sweep-") as tmp:
        for label, workers in (("one process", 0), ("LocalCluster, 1 worker", 1),
                               ("LocalCluster, 2 workers", 2)):
            r = timed_run(study, Path(tmp) / label.replace(" ", "_"), workers)
            r["label"] = label
            runs.append(r)
            print(f"{label}: {r['computed']} points computed in {r['wall_s']:.1f} s, "
                  f"{r['failed']} failed, digest {r['digest']}, load {r['load']:.2f}", flush=True)
        again = timed_run(study, Path(tmp) / "LocalCluster,_2_workers", 2)
        again["label"] = "rerun, unchanged (2 workers' cache)"
        runs.append(again)
        print(f"{again['label']}: {again['computed']} points computed in {again['wall_s']:.1f} s, "
              f"digest {again['digest']}")
    base = runs[0]["wall_s"]
    one, two = runs[1]["wall_s"], runs[2]["wall_s"]
    identical = len({r["digest"] for r in runs}) == 1
    lines = [
        "# The sweep engine: cost per point and speed-up",
        "",
        f"- **Date and machine**: {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, "
        f"{platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; "
        "shared with other work — load average (1 min) during each run in the table.",
        f"- **Command**: `python -m hil.lab.sweep_scaling --study {args.study} --write`",
        f"- **Study**: {study.description.strip()} ({n} points; axes "
        f"{', '.join(f'`{a}`' for a in study.axes)})",
        "",
        "| run | points computed | failed | wall s | s per point | speed-up vs one process | load avg | table digest |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in runs:
        per = f"{r['wall_s'] / r['computed']:.2f}" if r["computed"] else "—"
        speed = f"{base / r['wall_s']:.2f}" if r["computed"] else "—"
        lines.append(f"| {r['label']} | {r['computed']} | {r['failed']} | {r['wall_s']:.1f} | "
                     f"{per} | {speed} | {r['load']:.2f} | `{r['digest']}` |")
    lines += [
        "",
        f"Tables identical across the runs: **{'yes' if identical else 'NO'}**; the rerun "
        f"computed {again['computed']} points. 2 workers against 1: {one / two:.2f}×. "
        f"A point costs {base / n:.2f} s in one process and {one / n:.2f} s on one worker "
        "(wall time over the points, start-up included) on this machine at the load average "
        f"shown ({os.cpu_count()} CPUs: a load above that leaves no core free, and the speed-up "
        "of a second worker is bounded by what the other work leaves). "
        "To size a cluster: wall ≈ points × (s per point) / workers on idle cores, while the "
        "points outnumber the workers; a point's cost grows with its cycle's duration (lockstep "
        "at the host's tick rate) and is several times larger on the electrical model.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        DOC.write_text(text, encoding="utf-8")
        print(f"→ {DOC}")
    return 0 if identical and again["computed"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
