"""``hil sweep STUDY.yaml``: every point of a study, cached, into one table, plots and a page.
Imports only argparse at the top: the engine loads when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> None:
    from hil.cli import number
    p = sub.add_parser(
        "sweep", help="run a study file's points (grid or random) into one table",
        description="Expand a study file (base run + axes) into points, run each point not "
                    "already in the cache (lockstep sil or simulate) on Dask — a LocalCluster "
                    "over this machine's cores, or --scheduler — or in this process, and write "
                    "table.csv, a plot per axis and report.md.",
        epilog="example: hil sweep profiles/studies/estimator.yaml --workers 2 --out runs/estimator",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("study", type=Path, help="study file (YAML)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: runs/sweep-STUDY)")
    p.add_argument("--cache", type=Path, default=None, help="point cache folder (default: OUT/cache)")
    p.add_argument("--workers", type=number(int, ge=0, le=4096), default=None, metavar="N",
                   help="LocalCluster workers (default: one per core); 0: this process, no Dask")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="a running Dask scheduler instead of a LocalCluster")
    p.add_argument("--retry-failed", action="store_true", help="compute failed points again")
    p.add_argument("--no-figures", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from hil.errors import ConfigError
    from hil.progress import progress_bar
    from hil.sweep.runner import Cache, run_points
    from hil.sweep.study import load_study
    from hil.sweep.table import digest, rows, write_page, write_plots, write_table

    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise ConfigError("command line", "--scheduler", f"expected tcp://HOST:PORT, got {args.scheduler!r}")
    study = load_study(args.study)
    out = args.out or Path("runs") / f"sweep-{study.name}"
    cache = Cache(args.cache or out / "cache")
    stats = {"computed": 0, "cached": 0, "failed": 0}
    with progress_bar(f"sweep {study.name}", len(study.points), unit="points") as update:
        def on_result(point, result, computed):
            stats["computed" if computed else "cached"] += 1
            stats["failed"] += "error" in result
            update(stats["computed"] + stats["cached"])
        results = run_points(study.points, cache, workers=args.workers, scheduler=args.scheduler,
                             retry_failed=args.retry_failed, on_result=on_result)
    table = rows(study, results)
    write_table(table, out)
    plots = [] if args.no_figures else write_plots(study, table, out)
    write_page(study, table, out, plots, stats)
    print(f"sweep {study.name}: {len(table)} points ({stats['computed']} computed, "
          f"{stats['cached']} cached, {stats['failed']} failed) → {out / 'table.csv'} "
          f"(digest {digest(table)})")
    for r in table:
        if r["error"]:
            print(f"  point {r['point']} failed: {r['error']}")
    return 1 if stats["failed"] else 0
