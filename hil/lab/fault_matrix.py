#!/usr/bin/env python3
"""The fault matrix: every fault case run against the bench emulator, one row each —
fault → detection time (ticks) → reaction → final state → frames lost from the log.

Most cases run in lockstep SIL (host tick and emulator in one loop, deterministic, ~1 s each):
the fault is armed in the emulator's own comm-fault injector (the BENCH_CTRL kinds of the DBC),
or done to the emulator's outgoing frames on their way to the host (``wire``: drops, bursts,
duplicates, reordering, rewritten values with a correct CRC). The process-level cases (signals,
a bus that fails, a full disk, an emulator that stops answering) run the real-time host
(:class:`hil.host.runtime.HostRuntime`) on a python-can virtual bus with the emulator as an
in-process peer; "host killed" runs the emulator alone against its command watchdog.

"Frames lost from the log" compares what the host was handed and sent with what its recording
(frames.blf, read back with ``can.LogReader``) holds.

Each case states the outcome the design's rules give (DESIGN.md "Reception rules": a frame
with a bad CRC or a repeated or skipped counter is dropped; a controller is lost when its last
good frame is older than 3 ticks; lost drive → FAULT with ESTOP, lost load → STOPPING → SAFE):
``recovered`` (the run goes on to the end of its cycle, SAFE and not failed), ``SAFE`` (a trip:
STOPPING → SAFE, failed) or ``FAULT``. tests/faults/test_matrix.py asserts it for every row.

    .venv/bin/python tools/fault_matrix.py            # every case, markdown table
    .venv/bin/python tools/fault_matrix.py --fast     # lockstep cases only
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import can

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from drivers.bus import open_bus  # noqa: E402
from drivers.host import HostDrivers  # noqa: E402
import hil.bench.emulator as emulator_module  # noqa: E402
from hil.bench.emulator import Emulator  # noqa: E402
from hil.bench.model import BenchModel  # noqa: E402
from hil.bench.process import poll  # noqa: E402
from hil.host.runtime import HostRuntime  # noqa: E402
from hil.host.supervisor import Mode  # noqa: E402
from hil.host.tick import HostTick, _data_age  # noqa: E402
from hil.record import FrameRecorder  # noqa: E402
from hil.runner import host_receive_ids  # noqa: E402
from hil.session import Session, open_session  # noqa: E402

ESTOP_ID, HOST_CMD_ID = 0x010, 0x080
DRIVE_FB, DRIVE_FB2, LOAD_FB = 0x180, 0x181, 0x190
# A short cycle: from rest to 400 rpm in 0.5 s, held; faults hit at speed. The ramp back at
# 600 rpm/s (profiles/host.yaml) then takes ~0.7 s.
CYCLE = "description: fault matrix\npoints: [[0, 0], [0.1, 0], [0.6, 400], [{end}, 400]]\n"
ONSET_S = 0.8         # fault onset, seconds after RUN began (lockstep)
CYCLE_S = 1.4         # lockstep cycle length
RT_ONSET_S = 0.8      # the real-time cases: shorter, they take wall time
RT_CYCLE_S = 1.6
WATCHDOG_TICKS = 20   # `hil bench --watchdog-ms 20` at 1 kHz (hil/commands/bench.py)


# ----------------------------------------------------------------------------------------------
@dataclass
class Row:
    fault: str
    expect: str                  # recovered | SAFE (stop) | SAFE (trip) | FAULT
    detection: int | None        # ticks from onset to the first sign the host (or bench) saw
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

    @property
    def outcome(self) -> str:
        if self.final != "SAFE":
            return self.final
        if self.failed:
            return "SAFE (trip)"
        return "recovered" if self.reason == "cycle complete" else "SAFE (stop)"

    @property
    def ok(self) -> bool:
        if self.outcome != self.expect:
            return False
        if self.within is not None and (self.react_ticks is None or self.react_ticks > self.within):
            return False
        return self.lost == 0 or self.expect_lost_ok

    expect_lost_ok = False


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


def _rejected(host: HostTick) -> dict:
    return {v.name: n for v, n in host.drivers.receiver.counts.items() if n and v.name != "GOOD"}


def _log_lost(path: Path, rx: int, tx: int) -> int:
    frames = list(can.LogReader(str(path)))
    got_rx = sum(1 for m in frames if m.is_rx)
    return (rx - got_rx) + (tx - (len(frames) - got_rx))


# ----------------------------------------------------------------------------------------------
# lockstep: host tick ↔ emulator, one loop, deterministic
Wire = Callable[[list, int, int], list]   # (frames to the host, tick, onset) → delivered next tick


def lockstep(session: Session, log: Path, *, wire: Wire | None = None,
             at_onset: Callable[[Emulator, int], None] | None = None,
             onset_s: float = ONSET_S, max_ticks: int = 20_000) -> tuple[HostTick, dict]:
    """Run one case; returns the host and what was observed after the onset."""
    host = HostTick(session.settings, session.plant, session.cycle, session.scenario, inject=True)
    emu = fresh_emulator(session)
    recorder = FrameRecorder(log)
    dt = session.settings.dt
    onset = None
    seen: dict = {"detect": None, "leave_run": None, "estop": False, "rx": 0, "tx": 0,
                  "emulator": emu}
    rejected_before = 0
    to_host: list = []
    done_at = None
    for k in range(max_ticks):
        for m in to_host:
            m.timestamp = k * dt
            recorder.write(m, is_rx=True)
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
            _observe(host, k, onset, seen, rejected_before)
            if any(m.arbitration_id == ESTOP_ID for m in out.frames):
                seen["estop"] = True
        elif onset is not None:
            rejected_before = sum(_rejected(host).values())
        if onset is not None and k == onset and at_onset is not None:
            at_onset(emu, k)
        answers = []
        for m in out.frames:
            answers += emu.handle(m, k)
        answers += emu.release(k)
        to_host = wire(answers, k, onset) if (wire is not None and onset is not None) else answers
        if host.done:
            done_at = k if done_at is None else done_at
            if k - done_at >= 5:
                break
    recorder.close()
    seen["lost"] = _log_lost(log, seen["rx"], seen["tx"])
    return host, seen


_HEALTHY = {"INIT", "READY", "RUNNING", None}


def _observe(host: HostTick, k: int, onset: int, seen: dict, rejected_before: int) -> None:
    if seen["leave_run"] is None and host.mode != Mode.RUN:
        seen["leave_run"] = k - onset
    if seen["detect"] is not None:
        return
    fb = host.drivers.feedback(k)
    signs = (sum(_rejected(host).values()) > rejected_before,
             _data_age(fb.drive, k) > 0 or _data_age(fb.load, k) > 0,
             fb.drive.state not in _HEALTHY or fb.load.state not in _HEALTHY,
             bool(fb.drive.open_phase_mask), host.supervisor.tl_excess > 0,
             host.mode != Mode.RUN)
    if any(signs):
        seen["detect"] = k - onset


def _row(fault: str, expect: str, host: HostTick, seen: dict, within: int | None = None,
         note: str = "") -> Row:
    onset = seen.get("onset", 0)
    after = [(t, text) for t, text in host.events if t >= onset and "→" in text]
    reaction = "none"
    if after:
        first = after[0][1]
        if "cycle complete" in first:
            n = sum(_rejected(host).values())
            reaction = f"none: {n} frame(s) rejected, run goes on" if n else "none, run goes on"
        else:
            path = [after[0][1].split(":")[0]] + [t.split(":")[0].split("→")[1].strip()
                                                  for _, t in after[1:]]
            reaction = " → ".join(path) + f": {host.reason}"
    if seen["estop"]:
        reaction += " (ESTOP)"
    return Row(fault, expect, seen["detect"], reaction, host.mode.name, host.failed, host.reason,
               seen["lost"], _rejected(host), seen["estop"], seen["leave_run"], within, note)


# --- wires ---------------------------------------------------------------------------------
def drop(ids, n: int) -> Wire:
    """The first ``n`` frames of ``ids`` from the onset on never reach the host."""
    state = {"dropped": 0}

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


def duplicate(ids, ticks: int) -> Wire:
    """Every frame of ``ids`` arrives twice for ``ticks`` ticks (a gateway echoing frames)."""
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


def reorder(ids) -> Wire:
    """The frames of ``ids`` of the onset tick are held one tick and arrive after the next ones."""
    held: list = []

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


def rewrite(frame_id: int, start_after: int = 0, **changes) -> Wire:
    codec = HostDrivers().codec

    def wire(frames, k, onset):
        if k < onset + start_after:
            return frames
        return [_rewrite(m, codec, **changes) if m.arbitration_id == frame_id else m
                for m in frames]
    return wire


def runaway(frame_id: int, signal: str, per_tick: float) -> Wire:
    """``signal`` of ``frame_id`` reported ``per_tick`` higher each tick from the onset on: a
    reading that runs away at a rate the bench could really reach."""
    codec = HostDrivers().codec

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


# timeout of the design (DESIGN.md, profiles/host.yaml supervisor.link_timeout_ticks): a
# controller is lost when its last good frame is older than this; +1 tick of loop delay (the
# answer to tick k's command arrives at k+1), +1 for the tick the age first exceeds it
TIMEOUT = 3
LOST_WITHIN = 1 + TIMEOUT + 1


def lockstep_cases() -> list[tuple[str, str, dict, int | None]]:
    """(fault, expected outcome, lockstep kwargs, bound on ticks to leave RUN)."""
    both = (DRIVE_FB, LOAD_FB)
    cases = [
        # one frame lost: the next one's counter skips and it is dropped too (2 ticks without a
        # good frame ≤ 3) → nothing trips
        ("one DRIVE_FB dropped", "recovered", dict(wire=drop({DRIVE_FB}, 1)), None),
        ("burst of 2 DRIVE_FB dropped", "recovered", dict(wire=drop({DRIVE_FB}, 2)), None),
        # 3 dropped + the skipped-counter one = 4 ticks without a good frame > 3 → lost
        ("burst of 3 DRIVE_FB dropped", "FAULT", dict(wire=drop({DRIVE_FB}, 3)), LOST_WITHIN + 1),
        ("burst of 10 DRIVE_FB dropped", "FAULT", dict(wire=drop({DRIVE_FB}, 10)), LOST_WITHIN + 1),
        ("burst of 3 LOAD_FB dropped", "SAFE (trip)", dict(wire=drop({LOAD_FB}, 3)), LOST_WITHIN + 1),
    ]
    for d in range(1, 6):  # a steadily delayed stream is as stale as its delay
        cases.append((f"feedback delayed {d} tick(s), 200 ticks", "recovered" if d <= TIMEOUT
                      else "FAULT", dict(at_onset=arm("delay", "both", d, 200)),
                      None if d <= TIMEOUT else LOST_WITHIN + 1))
    cases += [
        ("every feedback frame duplicated, 100 ticks", "recovered", dict(wire=duplicate(both, 100)), None),
        ("feedback of one tick reordered behind the next", "recovered", dict(wire=reorder(both)), None),
        ("one DRIVE_FB with a bad CRC", "recovered",
         dict(at_onset=arm("corrupt_crc", "drive", 1, 1)), None),
        ("bad CRC on every DRIVE_FB", "FAULT", dict(at_onset=arm("corrupt_crc", "drive")), LOST_WITHIN),
        ("drive counter frozen (REPEAT_COUNTER, every frame)", "FAULT",
         dict(at_onset=arm("repeat_counter", "drive")), LOST_WITHIN),
        ("load frames frozen (STALE, every frame)", "SAFE (trip)",
         dict(at_onset=arm("stale", "load")), LOST_WITHIN),
        ("drive restart: counter back to 0", "recovered",
         dict(at_onset=lambda emu, k: emu.faults.restart("DRIVE")), None),
        ("drive restart: 10 ticks silent, counter from 0", "FAULT",
         dict(at_onset=lambda emu, k: (emu.faults.arm("silent", "drive", 0, 10, k),
                                       emu.faults.restart("DRIVE"))), LOST_WITHIN),
        ("drive reports an open phase (no FTC)", "recovered",
         dict(at_onset=lambda emu, k: setattr(emu, "open_mask", 0b00001)), None),
        ("drive reports FAULT state", "FAULT", dict(wire=rewrite(DRIVE_FB, State=3)), 2),
        ("load reports FAULT state", "SAFE (trip)", dict(wire=rewrite(LOAD_FB, State=3)), 2),
        # a reading the shaft cannot follow (the fastest it can change is ~9.5 rpm a tick:
        # hil.host.config.bench_plausibility) is dropped as implausible, so the drive is lost
        ("shaft speed reading jumps 400 → 1100 rpm", "FAULT",
         dict(wire=rewrite(DRIVE_FB, ShaftSpeed=1100.0)), LOST_WITHIN),
        # one it can: from the 350-400 rpm of the onset (the speed loop still settling) at
        # 8 rpm a tick, past 1050 rpm within 88 ticks, and the FAULT the tick after
        ("over-speed: reading runs away at 8 rpm/tick (past 1050 rpm)", "FAULT",
         dict(wire=runaway(DRIVE_FB, "ShaftSpeed", 8.0)), math.ceil((1050 - 350) / 8) + 1),
        # the motor torque at the DBC's limit makes eq. 39 ask for a TL beyond the DC machine's
        # rating: a trip after tl_excess_s = 0.05 s = 50 ticks (profiles/host.yaml)
        ("TL request above the bench rating", "SAFE (trip)",
         dict(wire=rewrite(DRIVE_FB, MotorTorque=30.0)), 1 + 50 + 2),
        ("emulator stops answering (SILENT both)", "FAULT",
         dict(at_onset=arm("silent", "both")), LOST_WITHIN),
    ]
    return cases


def run_lockstep(tmp: Path, only: str | None = None) -> list[Row]:
    session = short_session(CYCLE_S, tmp)
    rows = []
    for i, (fault, expect, kw, within) in enumerate(lockstep_cases()):
        if only and only not in fault:
            continue
        host, seen = lockstep(session, tmp / f"lockstep{i}.blf", **kw)
        rows.append(_row(fault, expect, host, seen, within))
    return rows


# ----------------------------------------------------------------------------------------------
# real time: HostRuntime on a virtual bus, the emulator polled after each tick in-process
class FailingBus(can.BusABC):
    """A bus wrapper whose send and receive fail from ``fail_at`` sends on: an interface that
    went down (python-can raises CanOperationError, as socketcan does with ENETDOWN)."""

    def __init__(self, inner: can.BusABC, fail_at: int):
        super().__init__(channel="failing")
        self.inner, self.fail_at, self.sends = inner, fail_at, 0

    def send(self, msg, timeout=None):
        self.sends += 1
        if self.sends > self.fail_at:
            raise can.CanOperationError("Network is down [Error Code 100]")
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout):
        if self.sends > self.fail_at:
            raise can.CanOperationError("Network is down [Error Code 100]")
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
    """One real-time run; ``peer_hook(n, emu)`` runs after the emulator's poll each tick and
    returns False to stop the emulator answering (killed)."""
    out.mkdir(parents=True, exist_ok=True)
    host = HostTick(session.settings, session.plant, session.cycle, session.scenario, inject=False)
    emu = fresh_emulator(session, accept_bench_ctrl=False)
    state = {"alive": True, "onset": None}

    with open_bus(f"virtual:{channel}") as bench_bus, \
            open_bus(f"virtual:{channel}", host_receive_ids(HostDrivers())) as host_bus:
        bus = bus_wrap(host_bus) if bus_wrap else host_bus

        def peer(n):
            if state["alive"]:
                poll(emu, bench_bus, n)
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


def _rt_row(fault, expect, host, result, out: Path, state, within=None, note="") -> Row:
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
    seen_at = next((t - onset for t, text in host.events if t >= onset), None)
    reason = host.reason.replace(f"{out}/", "")        # the table names no temporary folder
    return Row(fault, expect, seen_at, f"{reaction}: {reason}", host.mode.name, host.failed,
               host.reason, lost, _rejected(host), estop, leave, within, note)


def run_realtime(tmp: Path, only: str | None = None) -> list[Row]:
    session = short_session(RT_CYCLE_S, tmp)
    rows = []

    def want(name):
        return not only or only in name

    for sig in (signal.SIGINT, signal.SIGTERM):
        name = f"{sig.name} to the host"
        if not want(name):
            continue
        def hook(n, onset, emu, host, sig=sig):
            if n == onset:
                os.kill(os.getpid(), sig)
        out = tmp / f"rt-{sig.name}"
        host, result, emu, state = realtime_run(session, out, f"fm-{sig.name}", peer_hook=hook)
        rows.append(_rt_row(name, "SAFE (stop)", host, result, out, state, within=2))

    name = "SIGINT twice to the host"
    if want(name):
        def hook(n, onset, emu, host):
            if n in (onset, onset + 5):
                os.kill(os.getpid(), signal.SIGINT)
        out = tmp / "rt-sigint2"
        host, result, emu, state = realtime_run(session, out, "fm-sigint2", peer_hook=hook)
        rows.append(_rt_row(name, "SAFE (stop)", host, result, out, state, within=2,
                            note="second signal: no ramp"))

    name = "emulator killed (stops answering)"
    if want(name):
        def hook(n, onset, emu, host):
            return n < onset
        out = tmp / "rt-emukill"
        host, result, emu, state = realtime_run(session, out, "fm-emukill", peer_hook=hook)
        rows.append(_rt_row(name, "FAULT", host, result, out, state, within=LOST_WITHIN + 1))

    name = "interface down (send and receive fail)"
    if want(name):
        box = {}

        def wrap(bus):
            box["bus"] = FailingBus(bus, fail_at=10**9)
            return box["bus"]

        def hook(n, onset, emu, host):
            if n == onset:
                box["bus"].fail_at = box["bus"].sends
        out = tmp / "rt-ifdown"
        host, result, emu, state = realtime_run(session, out, "fm-ifdown", peer_hook=hook,
                                                bus_wrap=wrap)
        row = _rt_row(name, "FAULT", host, result, out, state, within=4)
        row.note = (f"bench watchdog {'tripped' if emu.latched else 'not tripped'}"
                    f" ({emu.counts.watchdog_trips})")
        rows.append(row)

    name = "disk full under the recording (ENOSPC)"
    if want(name):
        import hil.host.runtime as runtime_module
        disk = {"full": False}

        class FullDiskRecorder(FrameRecorder):
            def write(self, msg, is_rx):
                if disk["full"]:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
                super().write(msg, is_rx)

        def hook(n, onset, emu, host):
            if n == onset:
                disk["full"] = True
        out = tmp / "rt-diskfull"
        runtime_module.FrameRecorder = FullDiskRecorder
        try:
            host, result, emu, state = realtime_run(session, out, "fm-diskfull", peer_hook=hook)
        finally:
            runtime_module.FrameRecorder = FrameRecorder
        row = _rt_row(name, "SAFE (trip)", host, result, out, state, within=None,
                      note="nothing can be recorded after the disk filled")
        row.expect_lost_ok = True
        rows.append(row)

    name = "host killed (emulator alone, command watchdog)"
    if want(name):
        rows.append(host_killed(session))
    return rows


def host_killed(session: Session) -> Row:
    """The emulator's own command timeout: commands stop, the emulator must latch zero torque
    and disabled gates after ``WATCHDOG_TICKS`` and say FAULT to whoever asks next."""
    dt = session.settings.dt
    emu = fresh_emulator(session, accept_bench_ctrl=False)
    drivers = HostDrivers()
    from hil.units import rpm_to_rad_s
    last = 600
    for k in range(last):
        emu.handle(drivers.command(k, rpm_to_rad_s(min(k, 400)), 0.2, True, True, False), k)
        emu.watchdog(k, WATCHDOG_TICKS)
    detect = None
    for k in range(last, last + 200):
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
    return Row("host killed (emulator alone, command watchdog)", "FAULT", detect,
               f"emulator latches torque off, gates disabled; reports {state}",
               "FAULT" if safe and state == "FAULT" else "RUN", True,
               f"no HOST_CMD for {detect} ticks", 0, {}, False, detect, WATCHDOG_TICKS + 1)


def run_all(tmp: Path, fast: bool = False, only: str | None = None) -> list[Row]:
    rows = run_lockstep(tmp, only)
    if not fast:
        rows += run_realtime(tmp, only)
    return rows


def table(rows: list[Row]) -> str:
    lines = ["| fault | detection (ticks) | reaction | final state | frames lost from log | as designed |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        det = "–" if r.detection is None else str(r.detection)
        final = r.final + (" (failed)" if r.failed and r.final == "SAFE" else "")
        lines.append(f"| {r.fault} | {det} | {r.reaction} | {final} | {r.lost} | "
                     f"{'yes' if r.ok else 'NO'} ({r.expect}) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fast", action="store_true", help="lockstep cases only")
    ap.add_argument("--only", default=None, help="cases whose name contains this text")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fault-matrix-") as tmp:
        rows = run_all(Path(tmp), args.fast, args.only)
    print(table(rows))
    bad = [r.fault for r in rows if not r.ok]
    print(f"\n{len(rows)} cases in {time.perf_counter() - t0:.1f} s; "
          f"{'all as designed' if not bad else 'NOT as designed: ' + ', '.join(bad)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
