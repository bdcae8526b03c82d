"""The fault matrix: every fault case run against the bench emulator, one row each —
fault → frames it altered → the host's first sign of it, at which tick → reaction → final state
→ frames lost from the log.

Most cases run in lockstep SIL (host tick and emulator in one loop, deterministic, ~0.3 s each):
the fault is armed in the emulator's own comm-fault injector (the BENCH_CTRL kinds of the DBC),
done to the bench itself (an open phase, a controller restart), or done to the emulator's
outgoing frames on their way to the host (``wire``: drops, bursts, duplicates, reordering,
rewritten values with a correct CRC). The process-level cases (signals, a bus that fails, a
full disk, an emulator that stops answering) run the real-time host
(:class:`hil.host.runtime.HostRuntime`) on a python-can virtual bus with the emulator as an
in-process peer; "host killed" runs the emulator alone against its command watchdog.

A row passes only when its fault was injected, detected and handled as the rules say:
- *injected*: frames were altered on their way to the host, counted by comparing what went
  into each injecting stage with what came out (not by asking the injector), or frames reported
  the bench fault; for the process-level cases, the signals sent, the sends and writes refused,
  the ticks without commands or answers;
- *detected*: the host's sign of it — a reception class it counted (drivers/README.md,
  "Reception rules"), the data age it saw, a mode it entered, an event it logged — first shows
  at the tick the rules give (or within their bound);
- *handled*: the outcome the rules give — ``recovered`` (the run goes on to the end of its
  cycle, SAFE and not failed), ``reported`` (it goes on to the end, but ends failed with the
  fault in its reason), ``SAFE (stop)``, ``SAFE (trip)`` (STOPPING → SAFE, failed) or
  ``FAULT`` — within the rule's bound on the ticks to leave RUN, with no frame missing from the
  recording (frames.blf, read back with ``can.LogReader``).

With the injection switched off (``--no-inject``), every row must fail: the self-check of the
checks (tests/faults/test_matrix.py runs it).

    .venv/bin/python -m hil.lab.fault_matrix            # every case, markdown table
    .venv/bin/python -m hil.lab.fault_matrix --fast     # lockstep cases only
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import signal
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import can

from enps_drivers.bus import open_bus
from enps_drivers.dbc import load_protocol
from enps_drivers.harness import Harness
from enps_drivers.host import HostDrivers
import hil.bench.emulator as emulator_module
from hil.bench.emulator import Emulator
from hil.bench.model import BenchModel
from hil.bench.process import poll
from hil.errors import ConfigError, HilError
from hil.host.runtime import HostRuntime
from hil.host.supervisor import Mode
from hil.host.tick import HostTick, data_age
from hil.record import FrameRecorder
from hil.session.realtime import host_receive_ids
from hil.session.config import Session, open_session

PROTOCOL = load_protocol()
ESTOP_ID, HOST_CMD_ID = (PROTOCOL.frame(n).frame_id for n in ("ESTOP", "HOST_CMD"))
DRIVE_FB, LOAD_FB = (PROTOCOL.frame(n).frame_id for n in ("DRIVE_FB", "LOAD_FB"))
# A short cycle: from rest to 400 rpm in 0.5 s, held; faults hit at speed. The ramp back at
# 600 rpm/s (profiles/host.yaml) then takes ~0.7 s.
CYCLE = "description: fault matrix\npoints: [[0, 0], [0.1, 0], [0.6, 400], [{end}, 400]]\n"
ONSET_S = 0.8         # fault onset, seconds after RUN began (lockstep)
CYCLE_S = 1.4         # lockstep cycle length
RT_ONSET_S = 0.8      # the real-time cases: shorter, they take wall time
RT_CYCLE_S = 1.6
WATCHDOG_TICKS = 20   # `hil bench --watchdog-ms 20` at 1 kHz (hil/commands/bench.py)
PHASES_REPORTED = "which the scenario does not open"   # the host's event (hil/host/tick.py)


# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sign:
    """The host's first sign of a fault and when the rules say it shows: ``what`` is a
    reception class (a :class:`enps_drivers.receiver.Verdict` name) the host counts, ``age N`` (its
    data age reaches N ticks), a mode it enters, or ``phases reported`` (its event); ``at`` the
    ticks after the onset, exact or a (first, last) window."""

    what: str
    at: int | tuple[int, int]

    def met(self, tick: int | None) -> bool:
        lo, hi = (self.at, self.at) if isinstance(self.at, int) else self.at
        return tick is not None and lo <= tick <= hi

    def __str__(self) -> str:
        at = self.at if isinstance(self.at, int) else f"{self.at[0]}-{self.at[1]}"
        return f"{self.what} at {at}"


@dataclass
class Row:
    fault: str
    expect: str                  # recovered | reported | SAFE (stop) | SAFE (trip) | FAULT
    sign: Sign                   # the detection the rules give
    detected: int | None         # ticks from onset to the host's first ``sign.what``
    injected: int                # frames altered (or signals, refusals...) by the fault
    reaction: str
    final: str                   # mode at the end
    failed: bool
    reason: str
    lost: int                    # frames handed/sent but missing from the recording
    rejected: dict = field(default_factory=dict)
    estop: bool = False          # ESTOP sent after the onset
    react_ticks: int | None = None   # ticks from onset to leaving RUN
    within: int | None = None    # the design's bound on react_ticks
    note: str = ""
    expect_lost_ok: bool = False

    @property
    def outcome(self) -> str:
        if self.final != "SAFE":
            return self.final
        if self.reason.startswith("cycle complete"):
            return "reported" if self.failed else "recovered"
        return "SAFE (trip)" if self.failed else "SAFE (stop)"

    @property
    def problems(self) -> list[str]:
        """What keeps this row from passing (none: as designed)."""
        out = []
        if self.injected <= 0:
            out.append("fault not injected")
        if not self.sign.met(self.detected):
            seen = "never" if self.detected is None else f"at {self.detected}"
            out.append(f"not detected as designed ({self.sign}; seen {seen})")
        if self.outcome != self.expect:
            out.append(f"ended {self.outcome}")
        if self.within is not None and (self.react_ticks is None or self.react_ticks > self.within):
            out.append(f"left RUN after {self.react_ticks} ticks (bound {self.within})")
        if self.lost and not self.expect_lost_ok:
            out.append(f"{self.lost} frames missing from the recording")
        return out

    @property
    def ok(self) -> bool:
        return not self.problems


def short_session(duration: float, tmp: Path, **kw) -> Session:
    path = tmp / "fault_cycle.yaml"
    path.write_text(CYCLE.format(end=duration + 1.0), encoding="utf-8")
    return open_session(cycle=str(path), duration=duration, mechanical=True, **kw)


_MODELS: dict = {}


def fresh_emulator(session: Session, accept_bench_ctrl: bool = True) -> Emulator:
    """A new emulator on a shared compiled bench model (the model is pure — its state is
    passed in and out — and compiling it takes ~2 s, most of a lockstep case's time)."""
    key = (id(session.bench), session.settings.dt)
    model = _MODELS.get(key)
    if model is None:
        model = _MODELS[key] = BenchModel(session.bench, session.settings.dt)
    real = emulator_module.BenchModel
    emulator_module.BenchModel = lambda params, dt: model
    try:
        return Emulator(session.bench, session.settings.dt, accept_bench_ctrl=accept_bench_ctrl)
    finally:
        emulator_module.BenchModel = real


def _rewrite(msg: can.Message, codec, **changes) -> can.Message:
    """``msg`` with DBC values changed and its CRC recomputed (its counter kept): a frame the
    reception rules take as good — what a controller that really reports this would send."""
    fc = codec.by_id[msg.arbitration_id]
    values = fc.decode(bytes(msg.data))
    values.update(changes)
    return can.Message(arbitration_id=msg.arbitration_id, data=fc.encode(values),
                       is_extended_id=False, dlc=8, check=False)


def rejected(host: HostTick) -> dict:
    """The host's rejected frames by reception class (class name → count)."""
    return {v.name: n for v, n in host.drivers.receiver.counts.items() if n and v.name != "GOOD"}


def _log_lost(path: Path, rx: int, tx: int) -> int:
    frames = list(can.LogReader(str(path)))
    got_rx = sum(1 for m in frames if m.is_rx)
    return (rx - got_rx) + (tx - (len(frames) - got_rx))


class Witness:
    """Counts the frames a stage of the way to the host changed: per tick, the frames that did
    not come out as they went in (dropped, held, rewritten, added; a replaced frame counts
    once). It looks at the frames only, never at what the injector says it did."""

    def __init__(self):
        self.altered = 0

    def __call__(self, before: list, after: list) -> list:
        a = Counter((m.arbitration_id, bytes(m.data)) for m in before)
        b = Counter((m.arbitration_id, bytes(m.data)) for m in after)
        self.altered += max(sum((a - b).values()), sum((b - a).values()))
        return after


def _firsts(host: HostTick, onset: int, first: dict) -> dict:
    """Add to ``first`` the ticks after ``onset`` at which the host first entered each mode
    and first reported phases open that its scenario does not open (from its event log)."""
    for t, text in host.events:
        if t < onset:
            continue
        if "→" in text:
            mode = text.split("→")[1].split(":")[0].strip()
            first.setdefault(mode, t - onset)
        elif PHASES_REPORTED in text:
            first.setdefault("phases reported", t - onset)
    return first


# ----------------------------------------------------------------------------------------------
# lockstep: host tick ↔ emulator, one loop, deterministic
Wire = Callable[[list, int, int], list]   # (frames to the host, tick, onset) → delivered next tick


def lockstep(session: Session, log: Path, *, wire: Wire | None = None,
             at_onset: Callable[[Emulator, int], None] | None = None,
             onset_s: float = ONSET_S, max_ticks: int = 20_000) -> tuple[HostTick, dict]:
    """Run one case; returns the host and what was observed after the onset: ``first`` (sign →
    ticks after the onset it first showed), ``injected`` (frames altered on the way, plus
    DRIVE_FB frames reporting open phases), ``leave_run``, ``estop``, ``lost``."""
    host = HostTick(session.settings, session.plant, session.cycle, session.scenario, inject=True,
                    duration=session.options.get("duration"))
    emu = fresh_emulator(session)
    recorder = FrameRecorder(log)
    dt = session.settings.dt
    witness = Witness()
    process = emu.faults.process
    emu.faults.process = lambda frames, tick: witness(frames, process(frames, tick))
    drive_fb = host.drivers.codec.by_id[DRIVE_FB]
    onset = None
    seen: dict = {"first": {}, "leave_run": None, "estop": False, "rx": 0, "tx": 0,
                  "reporting": 0, "emulator": emu}
    counts = host.drivers.receiver.counts
    before: dict = {}
    max_age = 0
    to_host: list = []
    done_at = None
    for k in range(max_ticks):
        for m in to_host:
            m.timestamp = k * dt
            recorder.write(m, is_rx=True)
            if m.arbitration_id == DRIVE_FB and len(m.data) == drive_fb.spec.dlc \
                    and drive_fb.decode(bytes(m.data))["OpenPhaseMask"]:
                seen["reporting"] += 1
        seen["rx"] += len(to_host)
        out = host.step(k, to_host)
        for m in out.frames:
            m.timestamp = k * dt
            recorder.write(m, is_rx=False)
        seen["tx"] += len(out.frames)
        if onset is None and host.k_run is not None:
            onset = host.k_run + round(onset_s / dt)
            seen["onset"] = onset
        if onset is not None and k >= onset:
            first = seen["first"]
            for verdict, n in counts.items():
                if n > before.get(verdict, 0):
                    first.setdefault(verdict.name, k - onset)
            fb = host.drivers.feedback(k)
            age = min(max(data_age(fb.drive, k), data_age(fb.load, k)), 100)
            for a in range(max_age + 1, age + 1):
                first[f"age {a}"] = k - onset
            max_age = max(max_age, age)
            if seen["leave_run"] is None and host.mode != Mode.RUN:
                seen["leave_run"] = k - onset
            if any(m.arbitration_id == ESTOP_ID for m in out.frames):
                seen["estop"] = True
        before = dict(counts)
        if onset is not None and k == onset and at_onset is not None:
            at_onset(emu, k)
        answers = []
        for m in out.frames:
            answers += emu.handle(m, k)
        answers += emu.release(k)
        if wire is not None and onset is not None:
            to_host = witness(answers, wire(list(answers), k, onset))
        else:
            to_host = answers
        if host.done:
            done_at = k if done_at is None else done_at
            if k - done_at >= 5:
                break
    recorder.close()
    seen["lost"] = _log_lost(log, seen["rx"], seen["tx"])
    seen["injected"] = witness.altered + seen["reporting"]
    _firsts(host, seen.get("onset", 0), seen["first"])
    return host, seen


def _reaction(host: HostTick, onset: int) -> str:
    after = [text for t, text in host.events if t >= onset and "→" in text]
    if not after:
        return "none"
    if after[0].startswith("RUN → STOPPING: cycle complete"):
        n = sum(rejected(host).values())
        return (f"none: {n} frame(s) rejected, run goes on" if n else "none, run goes on") + \
            ("; reported" if host.failed else "")
    path = [after[0].split(":")[0]] + [t.split(":")[0].split("→")[1].strip() for t in after[1:]]
    return " → ".join(path) + f": {host.reason}"


def _row(case: "Case", host: HostTick, seen: dict) -> Row:
    onset = seen.get("onset", 0)
    reaction = _reaction(host, onset) + (" (ESTOP)" if seen["estop"] else "")
    return Row(case.fault, case.expect, case.sign, seen["first"].get(case.sign.what),
               seen["injected"], reaction, host.mode.name, host.failed, host.reason,
               seen["lost"], rejected(host), seen["estop"], seen["leave_run"], case.within)


# --- wires ---------------------------------------------------------------------------------
def _ids(names) -> frozenset[int]:
    return frozenset(PROTOCOL.frame(n).frame_id for n in names)


def drop(names, n: int) -> Wire:
    """The first ``n`` frames of each of ``names`` from the onset on never reach the host."""
    ids, state = _ids(names), {"dropped": 0}

    def wire(frames, k, onset):
        if k < onset:
            return frames
        out = []
        for m in frames:
            if m.arbitration_id in ids and state["dropped"] < n * len(ids):
                state["dropped"] += 1
                continue
            out.append(m)
        return out
    return wire


def duplicate(names, ticks: int) -> Wire:
    """Every frame of ``names`` arrives twice for ``ticks`` ticks (a gateway echoing frames)."""
    ids = _ids(names)

    def wire(frames, k, onset):
        if not onset <= k < onset + ticks:
            return frames
        out = []
        for m in frames:
            out.append(m)
            if m.arbitration_id in ids:
                out.append(can.Message(arbitration_id=m.arbitration_id, data=bytes(m.data),
                                       is_extended_id=False, dlc=m.dlc, check=False))
        return out
    return wire


def reorder(names) -> Wire:
    """The frames of ``names`` of the onset tick are held one tick and arrive after the next ones."""
    ids, held = _ids(names), []

    def wire(frames, k, onset):
        if k == onset:
            held.extend(m for m in frames if m.arbitration_id in ids)
            return [m for m in frames if m.arbitration_id not in ids]
        if k == onset + 1:
            out = frames + held
            held.clear()
            return out
        return frames
    return wire


def rewrite(name: str, start_after: int = 0, **changes) -> Wire:
    codec, frame_id = HostDrivers().codec, PROTOCOL.frame(name).frame_id

    def wire(frames, k, onset):
        if k < onset + start_after:
            return frames
        return [_rewrite(m, codec, **changes) if m.arbitration_id == frame_id else m
                for m in frames]
    return wire


def runaway(name: str, signal: str, per_tick: float) -> Wire:
    """``signal`` of ``name`` reported ``per_tick`` higher each tick from the onset on: a
    reading that runs away at a rate the bench could really reach."""
    codec, frame_id = HostDrivers().codec, PROTOCOL.frame(name).frame_id

    def wire(frames, k, onset):
        if k < onset:
            return frames
        fc = codec.by_id[frame_id]
        return [_rewrite(m, codec, **{signal: fc.decode(bytes(m.data))[signal]
                                      + per_tick * (k - onset + 1)})
                if m.arbitration_id == frame_id else m for m in frames]
    return wire


def arm(kind: str, target: str, param: int = 1, duration: int = 0):
    return lambda emu, k: emu.faults.arm(kind, target, param, duration, k)


def stranger(frame: Callable[[Harness], can.Message]):
    """Another node on the bus sends the emulator a BENCH_CTRL (built by its own harness)."""
    return lambda emu, k: emu.handle(frame(Harness()), k)


# timeout of the design (docs/design/reception.md, profiles/host.yaml
# supervisor.link_timeout_ticks): a controller is lost when its last good frame is older than
# this; +1 tick of loop delay (the answer to tick k's command arrives at k+1), +1 for the tick
# the age first exceeds it
TIMEOUT = 3
LOST_WITHIN = 1 + TIMEOUT + 1
# the host's first sight of a fault done at the onset: the bench's answer to the onset's
# command, one tick later (the loop delay)
FIRST = 1
# the bench's own state changed at the onset (an open phase): the answer to the onset's command
# still reports the state reached under the previous one; the next answer, a tick later, shows it
BENCH_STATE = FIRST + 1
# a controller whose frames stop reaching the host from FIRST on is lost when its last good
# frame (the one delivered at the onset) is older than TIMEOUT
LOST_AT = TIMEOUT + 1


@dataclass(frozen=True)
class Case:
    """One lockstep case: the fault (``wire`` and/or ``at_onset``), the outcome and sign the
    rules give, and their bound on the ticks to leave RUN."""

    fault: str
    expect: str
    sign: Sign
    wire: Wire | None = None
    at_onset: Callable | None = None
    within: int | None = None


def lockstep_cases() -> list[Case]:
    """The lockstep cases, each with fresh wire state."""
    both = ("DRIVE_FB", "LOAD_FB")
    cases = [
        # one frame lost: the next one's counter skips one value and it is dropped too (2
        # ticks without a good frame ≤ 3) → nothing trips
        Case("one DRIVE_FB dropped", "recovered", Sign("SKIPPED_COUNTER", FIRST + 1),
             wire=drop({"DRIVE_FB"}, 1)),
        Case("burst of 2 DRIVE_FB dropped", "recovered", Sign("SKIPPED_COUNTER", FIRST + 2),
             wire=drop({"DRIVE_FB"}, 2)),
        # 3 dropped + the skipped-counter one = 4 ticks without a good frame > 3 → lost
        Case("burst of 3 DRIVE_FB dropped", "FAULT", Sign("SKIPPED_COUNTER", FIRST + 3),
             wire=drop({"DRIVE_FB"}, 3), within=LOST_WITHIN + 1),
        Case("burst of 10 DRIVE_FB dropped", "FAULT", Sign("FAULT", LOST_AT),
             wire=drop({"DRIVE_FB"}, 10), within=LOST_WITHIN + 1),
        Case("burst of 3 LOAD_FB dropped", "SAFE (trip)", Sign("SKIPPED_COUNTER", FIRST + 3),
             wire=drop({"LOAD_FB"}, 3), within=LOST_WITHIN + 1),
    ]
    for d in range(1, 6):  # a steadily delayed stream is as stale as its delay
        lost = d > TIMEOUT
        cases.append(Case(f"feedback delayed {d} tick(s), 200 ticks", "FAULT" if lost else "recovered",
                          Sign("FAULT", LOST_AT) if lost else Sign(f"age {d}", d),
                          at_onset=arm("delay", "both", d, 200),
                          within=LOST_WITHIN + 1 if lost else None))
    cases += [
        Case("every feedback frame duplicated, 100 ticks", "recovered",
             Sign("REPEATED_COUNTER", FIRST), wire=duplicate(both, 100)),
        # the onset's answers arrive a tick late, after the next ones: those skip a counter
        # value, and the late ones come after them
        Case("feedback of one tick reordered behind the next", "recovered",
             Sign("SKIPPED_COUNTER", FIRST + 1), wire=reorder(both)),
        Case("one DRIVE_FB with a bad CRC", "recovered", Sign("BAD_CRC", FIRST),
             at_onset=arm("corrupt_crc", "drive", 1, 1)),
        Case("bad CRC on every DRIVE_FB", "FAULT", Sign("BAD_CRC", FIRST),
             at_onset=arm("corrupt_crc", "drive"), within=LOST_WITHIN),
        Case("drive counter frozen (REPEAT_COUNTER, every frame)", "FAULT",
             Sign("REPEATED_COUNTER", FIRST), at_onset=arm("repeat_counter", "drive"),
             within=LOST_WITHIN),
        # a frame sent again byte for byte repeats its counter (drivers/faults.py: STALE)
        Case("load frames frozen (STALE, every frame)", "SAFE (trip)",
             Sign("REPEATED_COUNTER", FIRST), at_onset=arm("stale", "load"), within=LOST_WITHIN),
        # the counter back to 0 is out of sequence once; the stream is in sequence from the next
        Case("drive restart: counter back to 0", "recovered", Sign("SKIPPED_COUNTER", FIRST),
             at_onset=lambda emu, k: emu.faults.restart("DRIVE")),
        Case("drive restart: 10 ticks silent, counter from 0", "FAULT", Sign("FAULT", LOST_AT),
             at_onset=lambda emu, k: (emu.faults.arm("silent", "drive", 0, 10, k),
                                      emu.faults.restart("DRIVE")), within=LOST_WITHIN),
        # a phase of the bench opens that the scenario (none) never opens: the drive keeps
        # running, the host says so in its log and its final status
        Case("drive reports an open phase (no FTC)", "reported",
             Sign("phases reported", BENCH_STATE),
             at_onset=lambda emu, k: setattr(emu, "open_mask", 0b00001)),
        # another node on the bus opens two phases through the emulator's BENCH_CTRL (within
        # what a scenario may ask, so the emulator obeys): the host sees it the same way
        Case("another node's BENCH_CTRL opens phases 4+5", "reported",
             Sign("phases reported", BENCH_STATE),
             at_onset=stranger(lambda h: h.phase_mask(0b11000))),
        Case("drive reports FAULT state", "FAULT", Sign("FAULT", FIRST),
             wire=rewrite("DRIVE_FB", State=3), within=2),
        Case("load reports FAULT state", "SAFE (trip)", Sign("STOPPING", FIRST),
             wire=rewrite("LOAD_FB", State=3), within=2),
        # a reading the shaft cannot follow (the fastest it can change is ~9.5 rpm a tick:
        # hil.host.config.bench_plausibility) is dropped as implausible, so the drive is lost
        Case("shaft speed reading jumps 400 → 1100 rpm", "FAULT",
             Sign("IMPLAUSIBLE_VALUE", FIRST), wire=rewrite("DRIVE_FB", ShaftSpeed=1100.0),
             within=LOST_WITHIN),
        # one it can: from the 350-400 rpm of the onset (the speed loop still settling) at
        # 8 rpm a tick, past 1050 rpm after 82-88 ticks, and the FAULT at that tick
        Case("over-speed: reading runs away at 8 rpm/tick (past 1050 rpm)", "FAULT",
             Sign("FAULT", (math.ceil((1050 - 400) / 8), math.ceil((1050 - 350) / 8) + 1)),
             wire=runaway("DRIVE_FB", "ShaftSpeed", 8.0), within=math.ceil((1050 - 350) / 8) + 1),
        # the motor torque at the DBC's limit makes eq. 39 ask for a TL beyond the DC machine's
        # rating from the first rewritten frame on: a trip once it has lasted more than
        # tl_excess_ticks = 50 ticks (profiles/host.yaml)
        Case("TL request above the bench rating", "SAFE (trip)", Sign("STOPPING", FIRST + 50),
             wire=rewrite("DRIVE_FB", MotorTorque=30.0), within=1 + 50 + 2),
        Case("emulator stops answering (SILENT both)", "FAULT", Sign("FAULT", LOST_AT),
             at_onset=arm("silent", "both"), within=LOST_WITHIN),
    ]
    return cases


def run_lockstep(tmp: Path, want: Callable[[str], bool] = lambda name: True,
                 inject: bool = True) -> list[Row]:
    session = short_session(CYCLE_S, tmp)
    rows = []
    for i, case in enumerate(lockstep_cases()):
        if not want(case.fault):
            continue
        fault = dict(wire=case.wire, at_onset=case.at_onset) if inject else {}
        host, seen = lockstep(session, tmp / f"lockstep{i}.blf", **fault)
        rows.append(_row(case, host, seen))
    return rows


# ----------------------------------------------------------------------------------------------
# real time: HostRuntime on a virtual bus, the emulator polled after each tick in-process
class FailingBus(can.BusABC):
    """A bus wrapper whose send and receive fail from ``fail_at`` sends on: an interface that
    went down (python-can raises CanOperationError, as socketcan does with ENETDOWN)."""

    def __init__(self, inner: can.BusABC, fail_at: int):
        super().__init__(channel="failing")
        self.inner, self.fail_at, self.sends = inner, fail_at, 0
        self.failures = 0          # sends and receives refused

    def _down(self) -> None:
        self.failures += 1
        raise can.CanOperationError("Network is down [Error Code 100]")

    def send(self, msg, timeout=None):
        self.sends += 1
        if self.sends > self.fail_at:
            self._down()
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout):
        if self.sends > self.fail_at:
            self._down()
        return self.inner._recv_internal(timeout)

    def shutdown(self):
        super().shutdown()


class FullDisk:
    """File wrapper whose writes raise ENOSPC once ``budget`` bytes have gone through."""

    def __init__(self, f, budget: int):
        self._f, self._budget = f, budget

    def write(self, data):
        self._budget -= len(data)
        if self._budget < 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self._f.write(data)

    def __getattr__(self, name):
        return getattr(self._f, name)


def realtime_run(session: Session, out: Path, channel: str, *, peer_hook=None, bus_wrap=None):
    """One real-time run; ``peer_hook(n, onset, emu, host)`` runs after the emulator's poll
    each tick and returns False to stop the emulator answering (killed)."""
    out.mkdir(parents=True, exist_ok=True)
    host = HostTick(session.settings, session.plant, session.cycle, session.scenario, inject=False)
    emu = fresh_emulator(session, accept_bench_ctrl=False)
    state = {"alive": True, "onset": None, "unanswered": 0}

    with open_bus(f"virtual:{channel}") as bench_bus, \
            open_bus(f"virtual:{channel}", host_receive_ids(HostDrivers())) as host_bus:
        bus = bus_wrap(host_bus) if bus_wrap else host_bus

        def peer(n):
            if state["alive"]:
                poll(emu, bench_bus, n)
            else:
                state["unanswered"] += 1
            emu.watchdog(n, WATCHDOG_TICKS)
            if state["onset"] is None and host.k_run is not None:
                state["onset"] = host.k_run + round(RT_ONSET_S / session.settings.dt)
            if peer_hook is not None and state["onset"] is not None:
                if peer_hook(n, state["onset"], emu, host) is False:
                    state["alive"] = False

        runtime = HostRuntime(host, bus, out, realtime=False, peer=peer)
        try:
            result = runtime.run()
        finally:
            if bus is not host_bus:
                bus.shutdown()
    # the bench's own clock goes on after the host has gone: its command watchdog
    for n in range(result.counts.ticks, result.counts.ticks + 2 * WATCHDOG_TICKS):
        emu.watchdog(n, WATCHDOG_TICKS)
    return host, result, emu, state


def _rt_row(fault, expect, sign: Sign, injected: int, host, result, out: Path, state,
            within=None, note="") -> Row:
    onset = state["onset"] or 0
    frames = list(can.LogReader(str(out / "frames.blf")))
    rx = sum(1 for m in frames if m.is_rx)
    tx = len(frames) - rx
    # sent counts what went on the bus; the last disabled command/ESTOP also goes in the log
    lost = (result.counts.drained - rx) + (result.counts.sent - tx)
    after = [(t, text) for t, text in host.events if t >= onset and "→" in text]
    leave = next((t - onset for t, text in after), None)
    reaction = " → ".join([after[0][1].split(":")[0]] + [t.split(":")[0].split("→")[1].strip()
                                                          for _, t in after[1:]]) if after else "none"
    if result.error and result.error not in host.reason:
        reaction += f" [{result.error}]"
    estop = any(m.arbitration_id == ESTOP_ID for m in frames if not m.is_rx)
    if estop:
        reaction += " (ESTOP)"
    reason = host.reason.replace(f"{out}/", "")        # the table names no temporary folder
    detected = _firsts(host, onset, {}).get(sign.what)
    return Row(fault, expect, sign, detected, injected, f"{reaction}: {reason}", host.mode.name,
               host.failed, host.reason, lost, rejected(host), estop, leave, within, note)


REALTIME_CASES = ("SIGINT to the host", "SIGTERM to the host", "SIGINT twice to the host",
                  "emulator killed (stops answering)", "interface down (send and receive fail)",
                  "disk full under the recording (ENOSPC)",
                  "host killed (emulator alone, command watchdog)")


def run_realtime(tmp: Path, want: Callable[[str], bool] = lambda name: True,
                 inject: bool = True) -> list[Row]:
    """The process-level cases; ``inject=False`` runs each without its fault (the self-check)."""
    session = short_session(RT_CYCLE_S, tmp)
    rows = []
    # a stop request is acted on at the tick it is seen: STOPPING within 2 ticks of the signal
    stop_sign = Sign("STOPPING", (0, 2))

    for sig in (signal.SIGINT, signal.SIGTERM):
        name = f"{sig.name} to the host"
        if not want(name):
            continue
        sent = []

        def hook(n, onset, emu, host, sig=sig, sent=sent):
            if n == onset and inject:
                sent.append(sig)
                os.kill(os.getpid(), sig)
        out = tmp / f"rt-{sig.name}"
        host, result, emu, state = realtime_run(session, out, f"fm-{sig.name}", peer_hook=hook)
        rows.append(_rt_row(name, "SAFE (stop)", stop_sign, len(sent), host, result, out, state,
                            within=2))

    name = "SIGINT twice to the host"
    if want(name):
        sent = []

        def hook(n, onset, emu, host):
            if n in (onset, onset + 5) and inject:
                sent.append(n)
                os.kill(os.getpid(), signal.SIGINT)
        out = tmp / "rt-sigint2"
        host, result, emu, state = realtime_run(session, out, "fm-sigint2", peer_hook=hook)
        rows.append(_rt_row(name, "SAFE (stop)", stop_sign, len(sent), host, result, out, state,
                            within=2, note="second signal: no ramp"))

    name = "emulator killed (stops answering)"
    if want(name):
        def hook(n, onset, emu, host):
            return n < onset or not inject
        out = tmp / "rt-emukill"
        host, result, emu, state = realtime_run(session, out, "fm-emukill", peer_hook=hook)
        rows.append(_rt_row(name, "FAULT", Sign("FAULT", (0, LOST_WITHIN + 1)),
                            state["unanswered"], host, result, out, state,
                            within=LOST_WITHIN + 1))

    name = "interface down (send and receive fail)"
    if want(name):
        box = {}

        def wrap(bus):
            box["bus"] = FailingBus(bus, fail_at=10**9)
            return box["bus"]

        def hook(n, onset, emu, host):
            if n == onset and inject:
                box["bus"].fail_at = box["bus"].sends
        out = tmp / "rt-ifdown"
        host, result, emu, state = realtime_run(session, out, "fm-ifdown", peer_hook=hook,
                                                bus_wrap=wrap)
        row = _rt_row(name, "FAULT", Sign("FAULT", (0, 4)), box["bus"].failures, host, result,
                      out, state, within=4)
        row.note = (f"bench watchdog {'tripped' if emu.latched else 'not tripped'}"
                    f" ({emu.counts.watchdog_trips})")
        rows.append(row)

    name = "disk full under the recording (ENOSPC)"
    if want(name):
        import hil.host.runtime as runtime_module
        disk = {"full": False, "refused": 0}

        class FullDiskRecorder(FrameRecorder):
            def write(self, msg, is_rx):
                if disk["full"]:
                    disk["refused"] += 1
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
                super().write(msg, is_rx)

        def hook(n, onset, emu, host):
            if n == onset and inject:
                disk["full"] = True
        out = tmp / "rt-diskfull"
        runtime_module.FrameRecorder = FullDiskRecorder
        try:
            host, result, emu, state = realtime_run(session, out, "fm-diskfull", peer_hook=hook)
        finally:
            runtime_module.FrameRecorder = FrameRecorder
        # the recording fails at the first write after the disk filled: the frames of that tick
        row = _rt_row(name, "SAFE (trip)", Sign("STOPPING", (0, 2)), disk["refused"], host,
                      result, out, state, within=None,
                      note="nothing can be recorded after the disk filled")
        row.expect_lost_ok = True
        rows.append(row)

    name = "host killed (emulator alone, command watchdog)"
    if want(name):
        rows.append(host_killed(session, inject))
    return rows


def host_killed(session: Session, inject: bool = True) -> Row:
    """The emulator's own command timeout: commands stop, the emulator must latch zero torque
    and disabled gates after ``WATCHDOG_TICKS`` and say FAULT to whoever asks next."""
    emu = fresh_emulator(session, accept_bench_ctrl=False)
    drivers = HostDrivers()
    from hil.units import rpm_to_rad_s
    last = 600

    def command(k):
        return drivers.command(k, rpm_to_rad_s(min(k, 400)), 0.2, True, True, False)
    for k in range(last):
        emu.handle(command(k), k)
        emu.watchdog(k, WATCHDOG_TICKS)
    detect, withheld = None, 0
    for k in range(last, last + 200):
        if inject:
            withheld += 1
        else:
            emu.handle(command(k), k)
        emu.watchdog(k, WATCHDOG_TICKS)
        if emu.latched and detect is None:
            detect = k - (last - 1)
    fb = emu.fb
    # a new host (or the same one restarted) asks: the answer says FAULT until disabled
    answer = emu.handle(drivers.command(last + 200, 0.0, 0.0, True, True, False), last + 200)
    reply = HostDrivers()
    for m in answer:
        reply.receive(m, 0)
    state = reply.feedback(0).drive.state
    safe = emu.latched == "WATCHDOG" and fb.drive.torque == 0.0 and fb.load.load_torque == 0.0
    # latched when the last command is more than WATCHDOG_TICKS old
    return Row("host killed (emulator alone, command watchdog)", "FAULT",
               Sign("bench watchdog", WATCHDOG_TICKS + 1), detect, withheld,
               f"emulator latches torque off, gates disabled; reports {state}",
               "FAULT" if safe and state == "FAULT" else "RUN", True,
               f"no HOST_CMD for {detect} ticks", 0, {}, False, detect, WATCHDOG_TICKS + 1)


def case_names() -> list[str]:
    return [c.fault for c in lockstep_cases()] + list(REALTIME_CASES)


def run_all(tmp: Path, fast: bool = False, only: str | None = None,
            inject: bool = True) -> list[Row]:
    """Every case (``fast``: lockstep only) whose name contains ``only``; ``inject=False``
    runs each without its fault, where every row must fail.

    :raises ConfigError: ``only`` selects no case
    """
    names = [c.fault for c in lockstep_cases()] + ([] if fast else list(REALTIME_CASES))
    if only is not None and not any(only in n for n in names):
        raise ConfigError("--only", None, f"{only!r} is in the name of no case"
                                          f"{' of --fast' if fast else ''}")

    def want(name):
        return only is None or only in name

    rows = run_lockstep(tmp, want, inject)
    if not fast:
        rows += run_realtime(tmp, want, inject)
    return rows


def table(rows: list[Row]) -> str:
    lines = ["| fault | injected | detection (ticks after onset) | reaction | final state "
             "| frames lost from log | as designed |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        det = "–" if r.detected is None else str(r.detected)
        final = r.final + (" (failed)" if r.failed and r.final == "SAFE" else "")
        verdict = "yes" if r.ok else "NO: " + "; ".join(r.problems)
        lines.append(f"| {r.fault} | {r.injected} | {r.sign.what}: {det} | {r.reaction} | "
                     f"{final} | {r.lost} | {verdict} ({r.expect}) |")
    return "\n".join(lines)


MEASUREMENT = Path(__file__).resolve().parents[2] / "docs" / "measurements" / "fault-matrix.md"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.lab.fault_matrix",
                                 description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fast", action="store_true", help="lockstep cases only")
    ap.add_argument("--only", default=None, help="cases whose name contains this text")
    ap.add_argument("--no-inject", action="store_true",
                    help="run each case without its fault: the self-check, every row must fail")
    ap.add_argument("--write", type=Path, nargs="?", const=MEASUREMENT, default=None,
                    metavar="FILE.md", help="also write the table there (default docs/measurements/fault-matrix.md)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(prefix="fault-matrix-") as tmp:
            rows = run_all(Path(tmp), args.fast, args.only, inject=not args.no_inject)
    except HilError as exc:
        print(f"fault_matrix: {exc}", file=sys.stderr)
        return 2
    print(table(rows))
    bad = [r.fault for r in rows if not r.ok]
    took = f"{len(rows)} cases in {time.perf_counter() - t0:.1f} s"
    if args.no_inject:
        passed = [r.fault for r in rows if r.ok]
        print(f"\n{took} without their faults; "
              f"{'every row failed' if not passed else 'PASSED without a fault: ' + ', '.join(passed)}")
        return 1 if passed else 0
    verdict = f"{took}; {'all as designed' if not bad else 'NOT as designed: ' + ', '.join(bad)}"
    print(f"\n{verdict}")
    if args.write is not None:
        from hil.lab.benchmarks import write_page

        command = " ".join(["python -m hil.lab.fault_matrix", *(argv or sys.argv[1:])])
        write_page(args.write, "The fault matrix", command,
                   f"What each column means: [the study](../studies/fault-matrix.md).\n\n"
                   f"{table(rows)}\n\n{verdict}.")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
