"""The host's safety supervisor: a pure state machine that decides, each tick, what the host may
command. It never reads a clock or the bus; the host tick feeds it what it saw.

    INIT ──both controllers answering and healthy for settle_ticks──► ARMED ──arm_ticks──► RUN
      RUN ──cycle end, SIGINT/SIGTERM, a trip──► STOPPING ──stopped or stop_timeout──► SAFE
      any ──lost drive, drive fault, over-speed, non-finite value, a FAIL input──► FAULT (ESTOP)
      INIT, ARMED, RUN, STOPPING ──a second SIGINT/SIGTERM (STOP_NOW)──► SAFE at once

In STOPPING the speed reference ramps to zero, TL is zero, then both controllers are disabled.
FAULT sends ESTOP and disables at once: with the drive lost or failing, a ramp cannot be trusted.
SAFE and FAULT are terminal. ``code`` says why the run left RUN (hil.host.reasons), ``reason``
says it in one line for people. The tick's inputs (hil.host.inputs) are the only way in besides
the observation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from hil.config import param
from hil.host.inputs import Input, Kind
from hil.host.reasons import Reason
from hil.units import rad_s_to_rpm


class Mode(IntEnum):
    INIT = 0
    ARMED = 1
    RUN = 2
    STOPPING = 3
    SAFE = 4
    FAULT = 5


# the modes as module names: the tick compares with them (hil.host.tick's note)
_INIT, _ARMED, _RUN, _STOPPING, _SAFE, _FAULT = Mode
_STOP, _STOP_NOW, _FAIL = Kind.STOP, Kind.STOP_NOW, Kind.FAIL


@dataclass(frozen=True)
class SupervisorParams:
    overspeed: float = param(unit="rad/s", gt=0, doc="trip above this shaft speed")
    tl_rating: float = param(unit="N·m", gt=0, doc="bench load rating; a larger TL request trips")
    ramp_rate: float = param(unit="rad/s²", gt=0, doc="speed-reference ramp in STOPPING")
    stopped_speed: float = param(unit="rad/s", gt=0, doc="below this the shaft counts as stopped")
    link_timeout_ticks: int = param(3, ge=1, doc="a controller whose last good frame is older is lost")
    start_timeout_ticks: int = param(2000, ge=1, doc="give up if the controllers are not seen by then")
    settle_ticks: int = param(0, ge=0, doc="ticks both links must stay fresh and healthy in INIT "
                                           "before arming (0: the first such tick arms)")
    arm_ticks: int = param(50, ge=0, doc="ticks enabled at zero speed before the cycle starts")
    tl_excess_ticks: int = param(50, ge=1, doc="ticks a TL request may exceed the rating before a trip")
    stop_timeout_ticks: int = param(5000, ge=1, doc="STOPPING ends in SAFE after this many ticks regardless")


@dataclass  # not frozen: one is built every tick (hil.host.tick's note)
class Observation:
    """What the host tick saw this tick (the supervisor only reads it)."""
    drive_seen: bool
    drive_age: int          # ticks since the last good DRIVE_FB
    drive_healthy: bool     # the drive reports no fault
    load_seen: bool
    load_age: int
    load_healthy: bool
    omega: float            # measured shaft speed, rad/s
    tl_request: float       # TL the emulation law wants, before the guard
    finite: bool            # every value of this tick's computation is finite


@dataclass(frozen=True)
class Decision:
    mode: Mode
    drive_enable: bool
    load_enable: bool
    cycle_running: bool      # the navigation cycle and ship model advance
    speed_ref_cap: float     # |speed reference| may not exceed this (rad/s); inf in RUN
    zero_tl: bool
    estop: bool              # send ESTOP this tick
    reason: str              # for people
    code: Reason             # for programs (the ESTOP frame's Reason)


# what ARMED and RUN decide never varies: built once, not on every tick (Decision is frozen)
_ARMED_DECISION = Decision(mode=Mode.ARMED, drive_enable=True, load_enable=True,
                           cycle_running=False, speed_ref_cap=0.0, zero_tl=True, estop=False,
                           reason="", code=Reason.NONE)
_RUN_DECISION = Decision(mode=Mode.RUN, drive_enable=True, load_enable=True, cycle_running=True,
                         speed_ref_cap=math.inf, zero_tl=False, estop=False, reason="",
                         code=Reason.NONE)


@dataclass
class Supervisor:
    p: SupervisorParams
    dt: float                # tick period, s (the supervisor counts ticks)
    mode: Mode = Mode.INIT
    reason: str = ""
    code: Reason = Reason.NONE
    since: int = 0           # tick the current mode was entered
    tl_excess: int = 0
    settled: int = 0         # consecutive INIT ticks with both links fresh and healthy
    stop_from: float = 0.0   # speed when STOPPING began
    failed: bool = False     # the run ended because something went wrong

    def step(self, k: int, o: Observation, inputs: tuple[Input, ...] = ()) -> Decision:
        p = self.p
        stop = now = None
        if inputs:
            faulted = False
            for i in inputs:
                if i.kind is _FAIL:
                    faulted = faulted or self.mode != _FAULT
                    self.fail(k, i.reason, i.text)
                elif i.kind is _STOP:
                    stop = stop or i
                elif i.kind is _STOP_NOW:
                    now = now or i
                # a failure ends the run failed whatever the mode it finds (a recording that
                # fails after SAFE still failed the run)
                self.failed = self.failed or i.reason.failed
            if faulted:
                return self._decide(k, o, estop=True)
        if self.mode in (_SAFE, _FAULT):
            return self._decide(k, o)
        fault = self._fault(o)
        if fault:
            self._enter(k, Mode.FAULT, *fault)
            return self._decide(k, o, estop=True)
        if now is not None:      # the ramp's reason stays the run's reason
            self._enter(k, Mode.SAFE, *((self.code, self.reason) if self.mode == _STOPPING
                                        else (now.reason, now.text)))
            return self._decide(k, o)
        if self.mode == _INIT:
            fresh = o.drive_seen and o.load_seen and o.drive_age <= p.link_timeout_ticks \
                and o.load_age <= p.link_timeout_ticks and o.drive_healthy and o.load_healthy
            # a link that has just come up may answer in bursts (a controller still starting):
            # nothing is enabled yet, so wait for it to settle instead of tripping in ARMED
            self.settled = self.settled + 1 if fresh else 0
            if self.settled > p.settle_ticks:
                self._enter(k, Mode.ARMED, Reason.NONE, "")
            elif stop is not None:
                self._enter(k, Mode.SAFE, stop.reason, f"stopped before start: {stop.text}")
            elif k - self.since >= p.start_timeout_ticks:
                self._enter(k, Mode.SAFE, Reason.START_TIMEOUT, "controllers not seen healthy "
                                                                f"within {p.start_timeout_ticks} ticks")
        elif self.mode in (_ARMED, _RUN):
            trip = self._trip(o) or (stop and (stop.reason, stop.text))
            if trip:
                self.stop_from = abs(o.omega)
                self._enter(k, Mode.STOPPING, *trip)
            elif self.mode == _ARMED and k - self.since >= p.arm_ticks:
                self._enter(k, Mode.RUN, Reason.NONE, "")
            elif self.mode == _RUN:
                return _RUN_DECISION     # the usual tick: what _decide would return
        elif self.mode == _STOPPING:
            cap = self._ramp_cap(k)
            if (cap == 0.0 and abs(o.omega) < p.stopped_speed) or k - self.since >= p.stop_timeout_ticks:
                self._enter(k, Mode.SAFE, self.code, self.reason)
        return self._decide(k, o)

    def fail(self, k: int, code: Reason, text: str) -> None:
        """FAULT now, from outside the supervisor's own rules (a FAIL input; a value the
        protocol cannot carry): a FAULT already entered keeps its first reason."""
        self.failed = True
        if self.mode != _FAULT:
            self._enter(k, Mode.FAULT, code, text)

    # --- conditions -------------------------------------------------------------------------
    # the conditions return (code, text), or None when none holds
    def _fault(self, o: Observation) -> tuple[Reason, str] | None:
        p = self.p
        if not o.finite:
            return Reason.NON_FINITE, "non-finite value in the host tick"
        if self.mode == _INIT:
            return None
        if o.drive_age > p.link_timeout_ticks:
            return Reason.DRIVE_LOST, f"drive controller lost: no good DRIVE_FB for {o.drive_age} ticks"
        if not o.drive_healthy:
            return Reason.DRIVE_FAULT, "drive controller reports a fault"
        if abs(o.omega) > p.overspeed:
            return Reason.OVERSPEED, (f"over-speed: {rad_s_to_rpm(abs(o.omega)):.0f} rpm > "
                                      f"{rad_s_to_rpm(p.overspeed):.0f} rpm")
        return None

    def _trip(self, o: Observation) -> tuple[Reason, str] | None:
        p = self.p
        if o.load_age > p.link_timeout_ticks:
            return Reason.LOAD_LOST, f"load controller lost: no good LOAD_FB for {o.load_age} ticks"
        if not o.load_healthy:
            return Reason.LOAD_FAULT, "load controller reports a fault"
        self.tl_excess = self.tl_excess + 1 if abs(o.tl_request) > p.tl_rating else 0
        if self.tl_excess > p.tl_excess_ticks:
            return Reason.TL_EXCESS, (f"TL request {o.tl_request:.2f} N·m beyond the bench rating "
                                      f"{p.tl_rating:.2f} N·m for {self.tl_excess} ticks")
        return None

    # --- outputs ----------------------------------------------------------------------------
    def _enter(self, k: int, mode: Mode, code: Reason, text: str) -> None:
        self.mode, self.since = mode, k
        if code:
            self.code, self.reason = code, text
        self.failed = self.failed or code.failed

    def _ramp_cap(self, k: int) -> float:
        return max(0.0, self.stop_from - self.p.ramp_rate * (k - self.since) * self.dt)

    def _decide(self, k: int, o: Observation, estop: bool = False) -> Decision:
        m = self.mode
        if m == _RUN:
            return _RUN_DECISION
        if m == _ARMED:
            return _ARMED_DECISION
        if m == _STOPPING:
            return Decision(mode=m, drive_enable=True, load_enable=False, cycle_running=False,
                            speed_ref_cap=self._ramp_cap(k), zero_tl=True, estop=False,
                            reason=self.reason, code=self.code)
        return Decision(mode=m, drive_enable=False, load_enable=False, cycle_running=False,
                        speed_ref_cap=0.0, zero_tl=True, estop=estop, reason=self.reason,
                        code=self.code)
