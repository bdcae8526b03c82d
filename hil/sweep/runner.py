"""Running a study's points: those not in the cache, on Dask distributed (a LocalCluster over
this machine's cores, or a scheduler's address) or in this process (``workers=0``, or Dask not
installed). Each result is written to the cache as it arrives, so an interrupted sweep resumes."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Callable, Iterable

from hil.cluster import dask_available, dask_client, describe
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
    from dask.distributed import as_completed

    with dask_client("sweep", workers, scheduler, dashboard) as client:
        say(f"sweep: {len(todo)} points on {describe(client, dashboard)}")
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
    return results
