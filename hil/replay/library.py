"""``replay check RUN RUN ...``: a library of recorded runs checked on one cluster, one table.

Each run folder's trace (the frames file its manifest names) is checked as ``replay check``
checks one; on Dask every run's segments (hil.replay.segments) go to the same workers at
once. A run that cannot be checked (no manifest, a bad file) is a row saying why, and the
others go on. The exit status is the largest of the runs' (0 identical, 1 different, 2 bad
input, 3 incomplete, 4 undecided).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from hil.errors import ConfigError, HilError
from hil.replay.check import INCOMPLETE, UNDECIDABLE, CheckResult
from hil.replay.segments import SEGMENTS_PER_WORKER, Segmented, check_segment, on_cluster


@dataclass
class Row:
    run: str
    status: int
    verdict: str
    frames: int = 0
    ticks: int = 0
    seconds: float = 0.0          # checking time (summed over its segments on a cluster)
    trace_s: float = 0.0

    def cells(self) -> list[str]:
        speed = f"{self.trace_s / self.seconds:,.0f}×" if self.seconds > 0 and self.ticks else "—"
        return [self.run, self.verdict, f"{self.frames:,}", f"{self.ticks:,}",
                f"{self.seconds:.1f}", speed]


HEADER = ["run", "verdict", "frames compared", "ticks", "check s", "real time"]


def trace_in(path: Path) -> Path:
    """``path`` itself, or for a run folder the frames file its manifest names.

    :raises ConfigError: a folder without a run manifest or without a recorded trace
    """
    path = Path(path)
    if not path.is_dir():
        return path
    from hil.replay.runinfo import load_manifest
    m = load_manifest(path / "manifest.json")
    name = (m.get("trace") or {}).get("file") or m.get("frames_file")
    if not name:
        raise ConfigError(path, "manifest.json", "this run recorded no frames (hil sil --trace "
                                                 "records them)")
    return path / name


def row_of(run: str, res: CheckResult, seconds: float) -> Row:
    st = res.status
    verdict = ("identical" if st == 0 else f"different at tick {res.first.tick:,}" if st == 1
               else f"cannot decide tick {res.undecided.tick:,}" if st == UNDECIDABLE
               else f"incomplete: {res.incomplete}" if st == INCOMPLETE else str(st))
    if st in (0, 1) and res.incomplete:
        verdict += " (partial)"
    return Row(run, st, verdict, res.compared, res.ticks, seconds, res.trace_s)


def check_library(traces: list[Path], overrides: dict | None = None, order: str = "auto",
                  allow_partial: bool = False, workers: int | None = None,
                  scheduler: str | None = None,
                  say: Callable[[str], None] = lambda line: None) -> list[Row]:
    """One row per trace, in the order given."""
    if not (workers or scheduler):
        rows = []
        for t in traces:
            t0 = time.perf_counter()
            try:
                job = Segmented(trace_in(t), None, overrides, order, allow_partial, pieces=1)
                res = job.result([check_segment(*a) for a in job.tasks()], 0.0)
            except HilError as exc:
                rows.append(Row(str(t), 2, f"bad input: {exc}"))
                continue
            rows.append(row_of(str(t), res, time.perf_counter() - t0))
        return rows
    from hil.cluster import dask_client, describe
    with dask_client("replay check", workers, scheduler) as client:
        n = len(client.scheduler_info()["workers"])
        pieces = max(1, -(-n * SEGMENTS_PER_WORKER // len(traces)))
        jobs: list[Segmented | HilError] = []
        for t in traces:
            try:
                jobs.append(Segmented(trace_in(t), None, overrides, order, allow_partial, pieces))
            except HilError as exc:
                jobs.append(HilError(f"bad input: {exc}"))
        tasks = [a for j in jobs if isinstance(j, Segmented) for a in j.tasks()]
        say(f"replay check: {len(traces)} runs in {len(tasks)} segments on {describe(client)}")
        parts = iter(on_cluster(client, tasks))
        rows = []
        for t, j in zip(traces, jobs):
            if isinstance(j, HilError):
                rows.append(Row(str(t), 2, str(j)))
                continue
            mine = [next(parts) for _ in j.segments]
            try:
                res = j.result(mine, 0.0)
            except HilError as exc:
                rows.append(Row(str(t), 2, f"bad input: {exc}"))
                continue
            rows.append(row_of(str(t), res, sum(p.wall_s for p in mine)))
        return rows


def table(rows: list[Row]) -> list[str]:
    cells = [HEADER] + [r.cells() for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(HEADER))]
    right = {2, 3, 4, 5}
    return ["  ".join(c.rjust(w) if i in right else c.ljust(w)
                      for i, (c, w) in enumerate(zip(line, widths))).rstrip() for line in cells]
