"""``replay check`` from a checkpoint, and in segments at once.

A run's checkpoints (:mod:`hil.host.checkpoint`) each say the host's whole state before some
tick and where that tick's frames begin in the trace. ``--from T`` restores the last one at or
before T and checks from there: a divergence in hour 11 is found without re-simulating hours
0-11. ``--workers N`` (or ``--scheduler``) cuts the trace at checkpoints into segments and
checks them at once, on Dask (:mod:`hil.cluster`), or one after the other in this process
without it.

Why the result is the sequential check's: the first segment starts, as the sequential check
does, from a host rebuilt from the manifest; each segment ends at the checkpoint the next one
starts from, and its host's state there must equal that checkpoint's. When every end state
does, each segment stepped from the very state the sequential check would have had, so every
frame compared, and the first difference, is the sequential check's. When one does not (other
code, a change that alters the state before any frame), the segments after it are not used: the
check goes on from that segment's own end state, one segment to the end, as the sequential
check would, and says so.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import fields, replace
from pathlib import Path
from typing import Callable

from hil.errors import ConfigError, HilError
from hil.host.checkpoint import Checkpoint, read_checkpoints
from hil.replay.check import CheckResult, check
from hil.replay.runinfo import RunInfo, run_info
from hil.replay.ticks import GroupStats
from hil.replay.source import TraceCounts

SEGMENTS_PER_WORKER = 3     # a slow worker on a shared machine holds the others up less


def run_checkpoints(trace: Path, info: RunInfo) -> list[Checkpoint]:
    """The checkpoints of the run whose own recording ``trace`` is ([] if none: another file,
    a run before checkpoints, or none asked for).

    :raises StateError: a checkpoint file that is not one
    """
    rec = info.manifest.get("checkpoints")
    trace_rec = info.manifest.get("trace")
    if not rec or not trace_rec or Path(trace).name != trace_rec.get("file"):
        return []
    try:
        if Path(trace).parent.resolve() != info.where.parent.resolve():
            return []
    except OSError:
        return []
    return [c for c in read_checkpoints(info.where.parent / rec["file"])
            if c.frames <= trace_rec.get("frames", c.frames)]


def from_time(trace: Path, t: float, manifest: Path | None = None, overrides: dict | None = None,
              order: str = "auto", progress: Callable | None = None,
              allow_partial: bool = False) -> CheckResult:
    """Check ``trace`` from its last checkpoint at or before ``t`` seconds (from its start
    when there is none).

    :raises ConfigError: no checkpoints beside the trace, or profiles other than the recorded
    """
    info = run_info(trace, manifest, overrides)
    cps = run_checkpoints(trace, info)
    if not cps:
        raise ConfigError(trace, "--from", "no checkpoints of this run beside it (recorded "
                                           "without them, or not the run's own frames file)")
    if info.overridden:
        raise ConfigError("command line", "--from", "a checkpoint holds the recorded profiles' "
                                                    "state: not with --ship/--bench/--host/...")
    start = next((c for c in reversed(cps) if c.t_s <= t), None)
    res = check(trace, manifest, overrides, order, progress, info, allow_partial, start=start)
    if start is not None and res.groups.commands:
        res.groups.first_tick = start.tick          # the span shown is the part checked
    return res


def plan(cps: list[Checkpoint], pieces: int) -> list[tuple[Checkpoint | None, Checkpoint | None]]:
    """(start, stop) of up to ``pieces`` segments of about equal ticks, cut at checkpoints."""
    if pieces <= 1 or not cps:
        return [(None, None)]
    end = 2 * cps[-1].tick - (cps[-2].tick if len(cps) > 1 else 0)   # about the last tick
    cuts: list[Checkpoint] = []
    for i in range(1, pieces):
        near = min(cps, key=lambda c: abs(c.tick - i * end / pieces))
        if not cuts or near.tick > cuts[-1].tick:
            cuts.append(near)
    bounds = [None, *cuts, None]
    return list(zip(bounds[:-1], bounds[1:]))


def check_segment(trace: str, manifest: str | None, overrides: dict | None, order: str,
                  allow_partial: bool, start: Checkpoint | None, stop: Checkpoint | None,
                  state: dict | None = None) -> CheckResult | HilError:
    """One segment (what a worker runs): :func:`hil.replay.check.check` from ``start`` to
    ``stop``; a user's mistake comes back as a plain HilError (its one line) to raise here."""
    try:
        return check(trace, manifest, overrides, order, allow_partial=allow_partial,
                     start=start, stop=stop, state=state)
    except HilError as exc:
        return HilError(str(exc))


class Segmented:
    """One trace's check cut into segments: :meth:`tasks` to run anywhere, :meth:`result`
    from what they returned, in order."""

    def __init__(self, trace: str | Path, manifest: str | Path | None = None,
                 overrides: dict | None = None, order: str = "auto",
                 allow_partial: bool = False, pieces: int | None = None):
        self.trace = Path(trace).resolve()
        self.manifest = Path(manifest).resolve() if manifest else None
        self.overrides, self.order, self.allow_partial = overrides, order, allow_partial
        self.info = run_info(self.trace, self.manifest, overrides)
        cps, self.why = _usable(self.trace, self.info)
        self.segments = plan(cps, len(cps) + 1 if pieces is None else pieces)

    def _args(self, start, stop, state=None) -> tuple:
        return (str(self.trace), self.manifest and str(self.manifest), self.overrides,
                self.order, self.allow_partial, start, stop, state)

    def tasks(self) -> list[tuple]:
        return [self._args(a, b) for a, b in self.segments]

    def result(self, parts: list, wall_s: float) -> CheckResult:
        """:raises HilError: a segment's (the first one's, in order)"""
        for p in parts:
            if isinstance(p, HilError):
                raise p
        res = combine(parts, self.info, lambda start, state: _raise(
            check_segment(*self._args(start, None, state))))
        res.wall_s, res.trace_s = wall_s, res.ticks * self.info.dt
        res.segments = len(self.segments)
        if self.why:
            res.notes += (self.why,)
        return res


def _raise(r):
    if isinstance(r, HilError):
        raise r
    return r


def check_segments(trace: str | Path, manifest: str | Path | None = None,
                   overrides: dict | None = None, order: str = "auto",
                   allow_partial: bool = False, workers: int | None = None,
                   scheduler: str | None = None,
                   say: Callable[[str], None] = lambda line: None) -> CheckResult:
    """Check ``trace`` in segments cut at its checkpoints (see the module docstring): on a
    LocalCluster of ``workers`` or on ``scheduler``, else here one after the other."""
    t0 = time.perf_counter()
    if not (workers or scheduler):
        job = Segmented(trace, manifest, overrides, order, allow_partial)
        return job.result([check_segment(*a) for a in job.tasks()], time.perf_counter() - t0)
    from hil.cluster import dask_client, describe
    with dask_client("replay check", workers, scheduler) as client:
        n = len(client.scheduler_info()["workers"])
        job = Segmented(trace, manifest, overrides, order, allow_partial,
                        n * SEGMENTS_PER_WORKER)
        say(f"replay check: {len(job.segments)} segments on {describe(client)}")
        parts = on_cluster(client, job.tasks())
        return job.result(parts, time.perf_counter() - t0)


def on_cluster(client, tasks: list[tuple]) -> list:
    """Every task's result, in order (each a :func:`check_segment` call)."""
    futures = [client.submit(check_segment, *a, pure=False) for a in tasks]
    return client.gather(futures)


def _usable(trace: Path, info: RunInfo) -> tuple[list[Checkpoint], str]:
    """The checkpoints to cut at, or none and why."""
    cps = run_checkpoints(trace, info)
    if not cps:
        return [], "no checkpoints beside this trace: checked in one piece"
    if info.overridden:
        return [], ("checked in one piece: the checkpoints hold the state of the recorded "
                    "profiles, not of --" + "/--".join(info.overridden))
    return cps, ""


def combine(parts: list[CheckResult], info: RunInfo,
            go_on: Callable[[Checkpoint, dict], CheckResult]) -> CheckResult:
    """The whole trace's result from its segments' (in order). ``go_on(checkpoint, state)``
    checks from that checkpoint's place to the end from ``state``: where a segment's end state
    is not the next one's start."""
    used: list[CheckResult] = []
    notes: list[str] = []
    for i, r in enumerate(parts):
        used.append(r)
        if r.status != 0 or not r.identical or r.incomplete:
            break
        if r.end_differs and i + 1 < len(parts):
            nxt = parts[i + 1].start
            notes.append(f"the state recomputed at tick {nxt.tick:,} is not its checkpoint's "
                         f"(first at {r.end_differs}): checked on from the recomputed state")
            used.append(go_on(nxt, r.end_state))
            break
    # a trace cut or unreadable in a later part is incomplete as the sequential check finds it
    incomplete = next((r.incomplete for r in parts if r.incomplete), "")
    last = used[-1]
    out = replace(last, start=parts[0].start, end_state=None, end_differs="")
    out.ticks = sum(r.ticks for r in used)
    out.compared = sum(r.compared for r in used)
    out.groups = _sum_groups([r.groups for r in used])
    out.counts = _sum_counts([r.counts for r in used], last.counts)
    if incomplete and not last.incomplete:
        out.incomplete = incomplete
        out.counts = next(r.counts for r in parts if r.incomplete)
        if out.identical and not out.partial:
            out.identical = False
    out.notes = tuple(notes) + last.notes
    return out


def _sum_groups(gs: list[GroupStats]) -> GroupStats:
    out = GroupStats(order=gs[0].order, first_tick=gs[0].first_tick, last_tick=gs[-1].last_tick)
    for f in fields(GroupStats):
        if f.name not in ("order", "first_tick", "last_tick"):
            setattr(out, f.name, sum(getattr(g, f.name) for g in gs))
    return out


def _sum_counts(cs: list[TraceCounts], last: TraceCounts) -> TraceCounts:
    odd = Counter()
    for c in cs:
        odd.update(c.odd)
    # frames are counted from the file's first in every segment: the last one's is the total
    return TraceCounts(frames=last.frames, odd=odd, expected=last.expected,
                       incomplete=last.incomplete)
