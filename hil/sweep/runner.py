"""Running a study's points: those not in the cache, on Dask distributed (a LocalCluster over
this machine's cores, or a scheduler's address) or in this process (``workers=0``, or Dask not
installed). Each result is written to the cache as it arrives, so an interrupted sweep resumes."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Callable, Iterable

from hil.errors import HilError
from hil.sweep.point import evaluate
from hil.sweep.study import Point


class Cache:
    """One JSON file per point, named by its key."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    def get(self, point: Point) -> dict | None:
        f = self.folder / f"{point.key}.json"
        try:
            return json.loads(f.read_text(encoding="utf-8"))["result"]
        except (OSError, ValueError, KeyError):
            return None   # absent or torn (killed mid-write): computed again

    def put(self, point: Point, result: dict) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        f = self.folder / f"{point.key}.json"
        tmp = f.with_suffix(".tmp")
        tmp.write_text(json.dumps({"key": point.key, "values": point.values, "result": result},
                                  default=str), encoding="utf-8")
        os.replace(tmp, f)


def dask_available() -> bool:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return False
    return True


def run_points(points: Iterable[Point], cache: Cache, *, workers: int | None = None,
               scheduler: str | None = None, dashboard: bool = True, retry_failed: bool = False,
               evaluate_fn: Callable[[dict], dict] = evaluate,
               on_result: Callable[[Point, dict, bool], None] = lambda p, r, fresh: None,
               say: Callable[[str], None] = lambda line: print(line, file=sys.stderr)) -> dict:
    """Every point's result (index → figures or error), computing only what the cache lacks.

    ``workers``: None → a LocalCluster of one worker per core; 0 → this process.
    ``on_result(point, result, computed)`` is called for each point as its result is known.
    """
    results, todo = {}, []
    for p in points:
        r = cache.get(p)
        if r is not None and not (retry_failed and "error" in r):
            results[p.index] = r
            on_result(p, r, False)
        else:
            todo.append(p)
    if not todo:
        return results

    def done(p: Point, r: dict) -> None:
        cache.put(p, r)
        results[p.index] = r
        on_result(p, r, True)

    if scheduler is None and (workers == 0 or not dask_available()):
        if workers != 0:
            say("sweep: Dask is not installed (pip install 'enps-hil[sweep]'): running in this process")
        for p in todo:
            done(p, evaluate_fn(p.inputs))
        return results
    if not dask_available():
        raise HilError(f"sweep --scheduler {scheduler}: needs Dask (pip install 'enps-hil[sweep]')")
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        n = workers or os.cpu_count() or 1
        # loopback only: this machine's cores, no listening on the network
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0" if dashboard else None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            raise HilError(f"sweep --scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        n_workers = len(client.scheduler_info()["workers"])
        link = f", dashboard {client.dashboard_link}" if dashboard and client.dashboard_link else ""
        say(f"sweep: {len(todo)} points on {n_workers} Dask workers ({client.scheduler.address}){link}")
        by_key: dict[str, list[Point]] = {}   # points of equal inputs run once
        for p in todo:
            by_key.setdefault(f"point-{p.key}", []).append(p)
        futures = client.map(evaluate_fn, [ps[0].inputs for ps in by_key.values()],
                             key=list(by_key), pure=False)
        for future, r in as_completed(futures, with_results=True, raise_errors=False):
            if not isinstance(r, dict):   # the worker itself died: the point's error
                r = {"error": f"{type(r).__name__}: {r}"}
            for p in by_key[future.key]:
                done(p, r)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results
