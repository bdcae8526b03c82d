"""``replay check``: re-run the host tick on the frames a run drained and compare every frame it
sends with the recorded one, bit for bit.

The host is rebuilt from the manifest (the profile texts the run used, or current profiles for
the kinds overridden), fed tick by tick (:mod:`hil.replay.ticks`), with each recorded tick
input (stops, failures, the run's end: hil.host.inputs) given back at the tick it was taken.
The first tick whose recomputed frames differ from the recorded ones (ID, payload or count) ends
the check; the report names the signals that differ and by how much, and a likely cause:
``config`` (a profile other than the recorded one), ``version`` (code or library versions other
than the recorded ones) or else ``model change``.

A trace that is not the whole run (shorter than its header says, an unreadable tail, a bad
timestamp, a manifest of another run: :mod:`hil.replay.source`, :mod:`hil.replay.runinfo`) is
``incomplete`` (exit status 3): not checked at all when that is known before reading; after a
difference the rest of the file is still read, so that frames missing before it are not taken
for a model change. ``allow_partial`` checks what is there and says how much it was.
A trace that cannot say which frames the host drained at some tick (a bus recording whose host
receipts are missing or do not match it) ends the check there, undecided (exit status 4),
never blamed on the model.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from enps_drivers.dbc import CRC_SIGNAL
from hil.errors import ConfigError
from hil.host.checkpoint import Checkpoint
from hil.host.state import first_difference, restore, save
from hil.host.tick import HostTick
from hil.replay.runinfo import RunInfo, run_info
from hil.replay.source import TraceCounts, open_trace, with_progress
from hil.replay.ticks import GroupStats, Undecided, Wire, group_ticks

CONFIG, VERSION, MODEL = "config", "version", "model change"
PROTOCOL_KINDS = ("mapping", "dbc")   # sources that decide how the frames are read
INCOMPLETE, UNDECIDABLE = 3, 4  # exit statuses besides 0 identical and 1 different
UNDECIDED = "trace cannot decide the host's inputs"


@dataclass(frozen=True)
class SignalDiff:
    frame: str
    signal: str
    recorded: float
    recomputed: float
    unit: str

    def text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        return (f"{self.frame}.{self.signal}: recorded {self.recorded:g}{u}, recomputed "
                f"{self.recomputed:g}{u} (Δ {self.recomputed - self.recorded:+g})")


@dataclass(frozen=True)
class Difference:
    tick: int
    t_s: float                    # trace time of the tick's command
    what: str                     # one line: which frame differs, or which is missing/extra
    signals: tuple[SignalDiff, ...]
    drain_gap_s: float            # command time − last drained frame's time (nan: nothing drained)


@dataclass(frozen=True)
class Cause:
    kind: str                     # CONFIG, VERSION or MODEL
    details: tuple[str, ...]


@dataclass
class CheckResult:
    trace: Path
    identical: bool = True        # every frame compared was equal (False: see first, incomplete)
    ticks: int = 0                # host ticks stepped
    compared: int = 0             # frames compared
    first: Difference | None = None
    undecided: Undecided | None = None   # the tick whose drain the trace cannot say, and why
    cause: Cause | None = None
    notes: tuple[str, ...] = ()
    groups: GroupStats = field(default_factory=GroupStats)
    counts: TraceCounts = field(default_factory=TraceCounts)
    reception: dict = field(default_factory=dict)    # the replayed host's reception classes
    final_mode: str = ""
    recorded_mode: str = ""
    wall_s: float = 0.0
    trace_s: float = 0.0          # trace time covered (ticks · dt)
    incomplete: str = ""          # why the trace is not the whole run ("" when nothing says so)
    partial: bool = False         # checked anyway, as far as the trace goes
    total: int | None = None      # frames the whole trace holds, when the file or manifest says
    refused: bool = False         # not replayed: the driver mapping is not the run's (cause)
    start: Checkpoint | None = None  # checked from this checkpoint (None: from the first tick)
    end_differs: str = ""         # a segment's end state is not its end checkpoint's: where
    end_state: dict | None = None   # that end state (to go on from it), when it differs
    segments: int = 1             # checked in this many segments (hil.replay.segments)

    @property
    def status(self) -> int:
        """``hil replay check``'s exit status: 0 identical, 1 different, 3 incomplete, 4 the
        trace cannot decide the host's inputs."""
        if self.incomplete and not self.partial:
            return INCOMPLETE
        if self.undecided:
            return UNDECIDABLE
        return 0 if self.identical else 1

    @property
    def speed(self) -> float:
        """Trace seconds per wall second."""
        return self.trace_s / self.wall_s if self.wall_s > 0 else math.inf

    def lines(self) -> list[str]:
        g = self.groups
        if self.refused:
            return [f"{self.trace}: not replayed: the driver mapping is not the run's",
                    f"  cause: {self.cause.kind}", *(f"    {x}" for x in self.cause.details)]
        if self.status == INCOMPLETE:
            return [f"{self.trace}: incomplete: {self.incomplete}; "
                    f"--allow-partial checks what is there"]
        head = (f"identical: {self.compared:,} frames over {self.ticks:,} ticks"
                if self.identical else f"cannot decide tick {self.undecided.tick}"
                if self.undecided else f"different at tick {self.first.tick}")
        out = [f"{self.trace}: {head} ({self.speed:,.0f}× real time)"]
        if self.start is not None:
            out.append(f"  from tick {self.start.tick:,} (t = {self.start.t_s:g} s, its "
                       f"checkpoint): the ticks before it were not checked")
        if self.incomplete:
            out.append(f"  partial: {self._how_much()}; incomplete: {self.incomplete}")
        if self.undecided:
            out.append(f"  cause: {self.cause.kind} at tick {self.undecided.tick}: "
                       f"{self.undecided.why}")
            out.append(f"    {self.compared:,} frames identical before it")
        elif not self.identical:
            d = self.first
            out.append(f"  at t = {d.t_s:.6f} s: {d.what}")
            out += [f"    {s.text()}" for s in d.signals]
            if not math.isnan(d.drain_gap_s):
                out.append(f"    last drained frame {d.drain_gap_s * 1e6:.0f} µs before the command")
            out.append(f"  cause: {self.cause.kind}")
            out += [f"    {x}" for x in self.cause.details]
        elif self.cause is not None and self.cause.details:
            out.append("  identical despite: " + "; ".join(self.cause.details))
        out += [f"  {x}" for x in g.lines()]
        out += [f"  trace: {x}" for x in self.counts.odd_lines()]
        if self.reception:
            odd = {k: v for k, v in self.reception.items() if k != "good" and v}
            if odd:
                out.append("  host reception: " + ", ".join(f"{v:,} {k}" for k, v in odd.items()))
        out += [f"  note: {x}" for x in self.notes]
        return out

    def _how_much(self) -> str:
        if not self.identical:
            return "the difference is in the part there is"
        n = self.counts.frames
        if not self.total:
            return f"checked the first {n:,} frames (how many the run wrote is not known)"
        return f"checked the first {n:,} of {self.total:,} frames ({100 * n // self.total} %)"


def check(trace: str | Path, manifest: str | Path | None = None, overrides: dict | None = None,
          order: str = "auto", progress: Callable[[int, int], None] | None = None,
          info: RunInfo | None = None, allow_partial: bool = False,
          start: Checkpoint | None = None, stop: Checkpoint | None = None,
          state: dict | None = None) -> CheckResult:
    """Replay ``trace`` through a rebuilt host tick and compare (see the module docstring).

    A segment of it (hil.replay.segments): from checkpoint ``start`` (its state, or ``state``
    instead) up to checkpoint ``stop``, whose state the host's must then equal (else
    ``end_differs`` says where, and ``end_state`` holds the host's).

    :raises TraceError: the file is not a readable trace
    :raises ConfigError: no or bad manifest, a bad override
    :raises ProtocolError: no valid command frame in the trace (another DBC)
    :raises StateError: ``start`` is not a state this code can restore
    """
    trace = Path(trace)
    if start is not None and order == "bus":
        raise ConfigError("command line", "--order", "a checkpoint's place is in the run's own "
                                                     "recording (order recorded), not a bus log")
    src = open_trace(trace, (start.frames, start.offset) if start else None,
                     stop.frames if stop else None)
    info = info or run_info(trace, Path(manifest) if manifest else None, overrides)
    other = info.config_differences(PROTOCOL_KINDS)
    if other:   # a host speaking another protocol cannot even read the run's frames
        src.close()
        return CheckResult(trace, identical=False, refused=True, cause=Cause(CONFIG, tuple(other)))
    s = info.session
    host = HostTick(s.settings, s.plant, s.cycle, s.scenario, duration=info.duration,
                    inject=info.manifest.get("options", {}).get("inject", True))
    if start is not None:
        restore(host, state if state is not None else start.state)
        order = "recorded"
    wire = Wire(host.drivers.mapping)
    inputs = info.tick_inputs()
    res = CheckResult(trace, groups=GroupStats(), counts=src.counts,
                      recorded_mode=str(info.manifest.get("final_mode", "")),
                      incomplete=src.counts.incomplete or info.disagreement(trace, src.size),
                      partial=allow_partial, total=src.counts.expected, start=start)
    if res.incomplete and not allow_partial:
        src.close()
        res.identical = False
        return res
    frames = with_progress(src, progress) if progress is not None else iter(src)
    t0 = time.perf_counter()
    step, compared, ticks = host.step, 0, 0
    groups = group_ticks(frames, wire, order, res.groups,
                         after=(start.tick - 1, 0) if start is not None else None)
    last = False
    try:
        try:
            for g in groups:
                k = g.k
                out = step(k, g.drained, inputs.get(k, ()) if inputs else ()).frames
                ticks += 1
                sent = g.sent
                if not sent:
                    continue
                if len(out) == len(sent) and all(
                        a.arbitration_id == b.arbitration_id and a.data == b.data
                        for a, b in zip(out, sent)):
                    compared += len(sent)
                    continue
                why = _inputs_differ(g, out, wire)
                if why:   # the replayed host drained other frames than the run's host counted
                    raise Undecided(k, why)
                res.first = _difference(g, out, wire)
                res.identical = False
                # a difference at the last tick of a cut trace may be the cut itself
                last = next(groups, None) is None
                break
        except Undecided as exc:
            res.identical, res.undecided = False, exc
        # read on: frames missing before a difference or an undecided tick make the trace
        # incomplete, which is the verdict then, not a model change
        for _ in frames:
            pass
    finally:
        src.close()
        res.wall_s = time.perf_counter() - t0
    res.ticks, res.compared = ticks, compared
    own_order = res.groups.order == "recorded"     # the host's: all it wrote, or not
    if not res.incomplete:
        res.incomplete = src.counts.incomplete or \
            (info.count_disagreement(src.counts.frames) if own_order and stop is None else "")
    if stop is not None and res.identical and not res.incomplete:
        end = save(host)
        res.end_differs = first_difference(end, stop.state) or ""
        res.end_state = end if res.end_differs else None
    if last and res.incomplete:          # the cut tick is not compared: the part before it is
        res.identical, res.first = True, None
    if own_order:
        res.total = res.total or info.recorded_frames
    res.trace_s = ticks * info.dt
    res.final_mode = host.mode.name
    res.reception = {v.value: n for v, n in host.drivers.receiver.counts.items()}
    res.cause = Cause(UNDECIDED, (res.undecided.why,)) if res.undecided else \
        _cause(info, res.identical)
    res.notes = tuple(info.notes())
    return res


def _cause(info: RunInfo, identical: bool) -> Cause | None:
    config, version = info.config_differences(), info.version_differences()
    if config:
        return Cause(CONFIG, tuple(config + version))
    if version:
        return Cause(VERSION, tuple(version))
    if identical:
        return None
    return Cause(MODEL, ("same profiles and versions as the run: the code computes something "
                         "else now, or the trace was not recorded in processing order",))


def _inputs_differ(g, out: list, wire: Wire) -> str:
    """Why the recomputed receipt says the replayed host drained other frames than the recorded
    receipt says the run's host did ("" when they agree, or the trace has no receipt)."""
    rid = wire.receipt_id
    rec = next((m for m in g.sent if m.arbitration_id == rid), None)
    new = next((m for m in out if m.arbitration_id == rid), None)
    if rec is None or new is None or rec.data == new.data:
        return ""
    a, b = wire.receipt_of(rec), wire.receipt_of(new)
    if a is None:
        return f"its recorded {wire.receipt.name} has a bad DLC or CRC"
    return (f"the frames the trace gives as drained at this tick are not those the host counted "
            f"({wire.receipt.name}: Drained {a[1]}, LastDigest 0x{a[2]:04X} recorded; "
            f"{b[1]}, 0x{b[2]:04X} from the trace's frames)")


def _difference(g, out: list, wire: Wire) -> Difference:
    codec = wire.codec
    drained_ts = [m.timestamp for m in g.drained]
    gap = g.t - max(drained_ts) if drained_ts else math.nan

    def name(m):
        fc = codec.by_id.get(m.arbitration_id)
        return fc.name if fc is not None else f"0x{m.arbitration_id:03X}"

    for i, (rec, new) in enumerate(zip(g.sent, out)):
        if rec.arbitration_id != new.arbitration_id:
            what = f"frame {i + 1} sent: recorded {name(rec)}, recomputed {name(new)}"
            return Difference(g.k, g.t, what, (), gap)
        if rec.data != new.data:
            return Difference(g.k, g.t, f"{name(rec)} payload differs",
                              _signal_diffs(codec, rec, new), gap)
    if len(g.sent) > len(out):
        extra = ", ".join(name(m) for m in g.sent[len(out):])
        what = f"recorded {extra} after the command; recomputed nothing more"
    else:
        extra = ", ".join(name(m) for m in out[len(g.sent):])
        what = f"recomputed {extra} after the command; the run sent nothing more"
    return Difference(g.k, g.t, what, (), gap)


def _signal_diffs(codec, rec, new) -> tuple[SignalDiff, ...]:
    fc = codec.by_id.get(rec.arbitration_id)
    if fc is None or len(rec.data) != fc.spec.dlc or len(new.data) != fc.spec.dlc:
        return ()
    a, b = fc.decode(bytes(rec.data)), fc.decode(bytes(new.data))
    out = []
    for s in fc.spec.signals:
        if s.name != CRC_SIGNAL and a[s.name] != b[s.name]:
            out.append(SignalDiff(fc.name, s.name, a[s.name], b[s.name], s.unit))
    return tuple(out)
