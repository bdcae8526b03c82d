"""``replay live``: drive a live plant with the recorded host output and compare its feedback
with the recorded feedback — does this bench (or emulator, or model version) still answer the
same commands the same way?

The recorded HOST_CMD (and ESTOP/BENCH_CTRL) frames go to the plant in tick order: in-process to
an :class:`~hil.bench.emulator.Emulator` (:class:`EmulatorPlant`, no bus, as fast as possible) or
over a bus at the original timing (:class:`BusPlant`). Each live answer is paired with the recorded
answer to the same command by its TickEcho and the main feedback values are compared (speed and
motor torque of the drive, load torque): maximum and RMS difference, and the first time any
differs by more than its tolerance.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import can

from hil.bench.emulator import Emulator
from hil.replay.pacer import Pacer, PacerStats
from hil.replay.runinfo import run_info
from hil.replay.source import TraceCounts, open_trace, with_progress
from hil.replay.ticks import GroupStats, Wire, group_ticks

# what is compared: (controller, domain value) of the host's driver mapping
COMPARED = (("drive", "speed"), ("drive", "torque"), ("load", "torque"))
_KEEP_TICKS = 512            # answers waiting for their partner longer than this are unmatched


class Plant(Protocol):
    def send(self, msg: can.Message, k: int) -> list[can.Message]:
        """Give the plant one host frame at host tick k; return the answers available now."""

    def poll(self, k: int) -> list[can.Message]:
        """Answers that became available since (delayed ones, bus receptions)."""


class EmulatorPlant:
    """The bench emulator in-process, exactly as ``sil`` drives it."""

    def __init__(self, emulator: Emulator):
        self.emulator = emulator

    def send(self, msg, k):
        return self.emulator.handle(msg, k)

    def poll(self, k):
        return self.emulator.release(k)


class BusPlant:
    """A bench or emulator process on a bus: send, then read whatever has arrived."""

    def __init__(self, bus: can.BusABC, answer_ids: frozenset[int]):
        self.bus, self.answer_ids = bus, answer_ids

    def send(self, msg, k):
        self.bus.send(msg)
        return []

    def poll(self, k, timeout: float = 0.0):
        out = []
        msg = self.bus.recv(timeout)
        while msg is not None:
            if msg.arbitration_id in self.answer_ids and not msg.is_error_frame:
                out.append(msg)
            msg = self.bus.recv(0.0)
        return out


@dataclass
class Channel:
    """Differences of one compared value (DBC units)."""

    name: str
    unit: str
    tolerance: float
    n: int = 0
    max_abs: float = 0.0
    sum_sq: float = 0.0
    max_at_s: float = math.nan

    def add(self, diff: float, t: float) -> bool:
        self.n += 1
        a = abs(diff)
        if a > self.max_abs:
            self.max_abs, self.max_at_s = a, t
        self.sum_sq += diff * diff
        return a > self.tolerance

    @property
    def rms(self) -> float:
        return math.sqrt(self.sum_sq / self.n) if self.n else math.nan


@dataclass
class LiveResult:
    channels: list[Channel]
    pairs: int = 0
    unmatched_live: int = 0
    unmatched_recorded: int = 0
    first_divergence_s: float | None = None
    first_divergence_tick: int | None = None
    first_divergence_what: str = ""
    ticks: int = 0
    groups: GroupStats = field(default_factory=GroupStats)
    counts: TraceCounts = field(default_factory=TraceCounts)
    timing: PacerStats | None = None

    @property
    def diverged(self) -> bool:
        return self.first_divergence_tick is not None

    def lines(self) -> list[str]:
        out = [f"{self.pairs:,} answers compared over {self.ticks:,} ticks"
               + (f"; unmatched: {self.unmatched_live:,} live, {self.unmatched_recorded:,} recorded"
                  if self.unmatched_live or self.unmatched_recorded else "")]
        for c in self.channels:
            out.append(f"  {c.name}: max |Δ| {c.max_abs:.6g} {c.unit}"
                       + (f" at {c.max_at_s:.3f} s" if c.n and c.max_abs > 0 else "")
                       + f", rms {c.rms:.6g} {c.unit} (tolerance {c.tolerance:g})")
        if self.diverged:
            out.append(f"first divergence at {self.first_divergence_s:.3f} s (tick "
                       f"{self.first_divergence_tick}): {self.first_divergence_what}")
        else:
            out.append("no divergence beyond the tolerances")
        if self.timing is not None:
            out += self.timing.lines()
        return out


class _Comparer:
    def __init__(self, wire: Wire, tolerances: dict[str, float], t_first: float, k_first: int):
        self.wire = wire
        self.t_first, self.k_first = t_first, k_first
        m = wire.mapping
        self.values = {}   # frame ID -> [(channel, signal)]
        self.channels = []
        for ctl, domain in COMPARED:
            b = next((b for b in getattr(m, ctl) if b.domain == domain), None)
            if b is None:
                continue
            fc = wire.codec[b.frame]
            name = f"{ctl} {domain}"
            ch = Channel(name, fc.spec.signal(b.signal).unit, tolerances.get(name, 0.0))
            self.channels.append(ch)
            self.values.setdefault(fc.frame_id, []).append((ch, b.signal))
        self.live: dict[tuple[int, int], tuple[dict, float]] = {}
        self.recorded: dict[tuple[int, int], dict] = {}
        self.last_live: dict[int, int] = {}
        self.res = LiveResult(self.channels)

    def _key(self, msg, k_ref: int, last: dict | None = None):
        """((frame ID, command tick), values) of an answer; ``last`` (per frame ID, the tick of
        the previous answer) makes the 8-bit echo unwrap along the answer stream itself, which a
        plant lagging by more than 256 commands does not confuse."""
        fid = msg.arbitration_id
        if fid not in self.values:
            return None
        eo = self.wire.echo_of(msg)
        if eo is None:
            return None
        echo, mod = eo
        if last is not None and fid in last:
            prev = last[fid]
            j = prev + 1 + ((echo - prev - 1) % mod)
        elif last is not None:     # a stream's first answer: to the first command or just after
            j = self.k_first + ((echo - self.k_first) % mod)
        else:
            j = k_ref - ((k_ref - echo) % mod)
        if last is not None:
            last[fid] = j
        return (fid, j), self.wire.codec.by_id[fid].decode(bytes(msg.data))

    def recorded_answer(self, msg, k_drain: int):
        got = self._key(msg, k_drain - 1)
        if got is not None:
            key, values = got
            if key in self.live:
                self._compare(key, values, *self.live.pop(key))
            else:
                self.recorded[key] = values

    def live_answer(self, msg, k_sent: int, t_cmd: float):
        got = self._key(msg, k_sent, self.last_live)
        if got is not None:
            key, values = got
            if key in self.recorded:
                self._compare(key, self.recorded.pop(key), values, t_cmd)
            else:
                self.live[key] = (values, t_cmd)

    def _compare(self, key, rec: dict, live: dict, t_cmd: float):
        res = self.res
        res.pairs += 1
        t = t_cmd - self.t_first
        for ch, signal in self.values[key[0]]:
            d = live[signal] - rec[signal]
            if ch.add(d, t) and res.first_divergence_tick is None:
                res.first_divergence_tick, res.first_divergence_s = key[1], t
                res.first_divergence_what = (f"{ch.name}: recorded {rec[signal]:g}, live "
                                             f"{live[signal]:g} {ch.unit}")

    def expire(self, k: int):
        # recorded answers wait for a lagging plant: measured along its answer stream
        live_at = min(self.last_live.values(), default=k)
        for store, attr, at in ((self.live, "unmatched_live", k),
                                (self.recorded, "unmatched_recorded", live_at)):
            old = [key for key in store if key[1] < at - _KEEP_TICKS]
            for key in old:
                del store[key]
            setattr(self.res, attr, getattr(self.res, attr) + len(old))


DEFAULT_TOLERANCES = {"drive speed": 0.0, "drive torque": 0.0, "load torque": 0.0}


def live(trace: str | Path, plant: Plant, wire: Wire | None = None,
         tolerances: dict[str, float] | None = None, pacer: Pacer | None = None,
         settle_s: float = 0.2, progress: Callable[[int, int], None] | None = None) -> LiveResult:
    """Send the recorded host frames of ``trace`` to ``plant`` and compare the answers.

    :param pacer: pace the commands at their recorded times (a bus plant); None: no waiting
    :param tolerances: per compared value ("drive speed", "drive torque", "load torque"), DBC
        units; a difference beyond it is a divergence (default 0: any difference)
    """
    wire = wire or Wire()
    tol = {**DEFAULT_TOLERANCES, **(tolerances or {})}
    src = open_trace(trace)
    frames = with_progress(src, progress) if progress is not None else iter(src)
    stats = GroupStats()
    groups = group_ticks(frames, wire, "auto", stats)
    cmp = None
    try:
        timed = ((g.t, g) for g in groups)
        stream = pacer.pace(timed) if pacer is not None else (g for _, g in timed)
        k, t_cmd = 0, math.nan
        for g in stream:
            k = g.k
            if cmp is None:
                cmp = _Comparer(wire, tol, g.t, g.k)
            for m in g.drained:
                cmp.recorded_answer(m, k)
            if not math.isnan(g.t):    # a tick whose command the trace lacks keeps the last time
                t_cmd = g.t
            for m in g.sent:
                for a in plant.send(m, k):
                    cmp.live_answer(a, k, t_cmd)
            for a in plant.poll(k):
                cmp.live_answer(a, k, t_cmd)
            cmp.res.ticks += 1
            if k % 256 == 0:
                cmp.expire(k)
        if isinstance(plant, BusPlant) and cmp is not None:   # the last answers in flight
            deadline = time.monotonic() + settle_s
            while time.monotonic() < deadline:
                for a in plant.poll(k, timeout=0.01):
                    cmp.live_answer(a, k, t_cmd)
    finally:
        src.close()
    res = cmp.res
    # the recorded answers to the last command were never drained by the host: not a mismatch
    res.unmatched_live += max(0, len(cmp.live) - len(cmp.values))
    res.unmatched_recorded += len(cmp.recorded)
    res.groups, res.counts = stats, src.counts
    res.timing = pacer.stats() if pacer is not None else None
    return res


def emulator_for(trace: str | Path, manifest: str | Path | None = None,
                 bench: str | None = None) -> Emulator:
    """The emulator the recorded run used (its bench profile, or ``bench`` instead)."""
    info = run_info(Path(trace), Path(manifest) if manifest else None, {"bench": bench})
    return Emulator(info.session.bench, info.dt, accept_bench_ctrl=True)
