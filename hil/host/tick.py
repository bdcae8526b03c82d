"""The host tick: one deterministic step from (state, frames drained at tick k) to the frames
to send. ``run`` (over a bus), ``sil`` (lockstep, no bus) and ``replay`` (from a log) all call
:meth:`HostTick.step` the same way, so a replay reproduces the recorded commands bit for bit.
What else changes the host (an operator's stop, a failure the runtime saw, the run's end) is a
tick input (hil.host.inputs) given to the same call and kept in ``inputs`` for the manifest.

Per tick: validate and ingest the drained frames → latest good telemetry with ages → ship
plant at the measured shaft speed → eq. 39 → safety supervisor → HOST_CMD (plus ESTOP and, for
the emulator, BENCH_CTRL fault injection from the scenario). Nothing here reads a clock.

The tick must fit in every real-time period (1 ms at 1 kHz, on a core it may share), so it is
kept allocation-light: the modes it compares with are module names, what it builds every tick
is a NamedTuple or a plain dataclass, and what never varies is built once
(docs/design/realtime.md has the budget).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Iterable, NamedTuple

import can

from enps_drivers.codec import EncodeError
from enps_drivers.faults import CONTROL_FRAME
from enps_drivers.harness import Harness
from enps_drivers.host import HostDrivers
from hil.cycles import Cycle
from hil.emulation import EmulationState, emulation_step
from hil.host.config import HostSettings
from hil.host.inputs import OPERATOR_KINDS, Input, Kind
from hil.host.reasons import Reason
from hil.host.supervisor import Decision, Mode, Observation, Supervisor
from hil.ship.plant import ShipPlant
from hil.results import CORE_COLUMNS
from hil.scenario import NO_FAULTS, Scenario
from hil.units import m_s_to_kt, rad_s_to_rpm, rpm_to_rad_s

# signals.csv of an emulated run: the simulate layout (full-scale values; the motor torque is
# the bench's scaled by 1/k) plus the bench's own quantities
HOST_COLUMNS = CORE_COLUMNS + ("tl_ref_Nm", "tl_Nm", "i_a_A", "bench_torque_Nm", "mode", "guard")
_HEALTHY_DRIVE = {"INIT", "READY", "RUNNING"}
# the ESTOP frame's Reason (drivers/bench.dbc's value table) for a FAULT's code; UNSPECIFIED
# for the others
ESTOP_REASONS = {Reason.DRIVE_LOST: "DRIVE_LOST", Reason.OVERSPEED: "OVERSPEED",
                 Reason.NON_FINITE: "NON_FINITE", Reason.ENCODE_REFUSED: "NON_FINITE"}
_CYCLE_END = (Input(Kind.STOP, Reason.CYCLE_COMPLETE, "cycle complete"),)
_INPUT_EVENT = {Kind.STOP: "stop requested: ", Kind.STOP_NOW: "stop requested: ",
                Kind.FAIL: "failure: ", Kind.ESTOP: "ESTOP: ", Kind.MARK: "mark: "}
_RUN, _STOPPING, _FAULT = Mode.RUN, Mode.STOPPING, Mode.FAULT
_IDLE = EmulationState()          # the emulation outside the cycle (immutable: built once)


class TickOutput(NamedTuple):
    frames: list[can.Message]        # to send, in order
    row: tuple | None                # a signals.csv row (every ``signals_every`` ticks)
    mode: Mode


def host_drivers(settings: HostSettings) -> HostDrivers:
    """The host's drivers with its reception rules: its link timeout, no feedback taken before
    its first command, the bench's plausibility rules. What re-classifies a run's frames must
    build them so too. A mapping whose load is a CiA 402 node gets enps_drivers.cia402's."""
    mapping = settings.mapping
    if mapping is not None and mapping.cia402 is not None:
        from enps_drivers.cia402 import Cia402Drivers
        return Cia402Drivers(mapping, mapping.cia402, settings.dt,
                             settings.supervisor.link_timeout_ticks, answers_only=True,
                             plausibility=settings.plausibility)
    return HostDrivers(mapping, timeout_ticks=settings.supervisor.link_timeout_ticks,
                       answers_only=True, plausibility=settings.plausibility)


class HostTick:
    """The host's whole state and its step function (see the module docstring)."""

    def __init__(self, settings: HostSettings, plant: ShipPlant, cycle: Cycle,
                 scenario: Scenario = NO_FAULTS, drivers: HostDrivers | None = None,
                 inject: bool = True, duration: float | None = None, receipts: bool = True):
        """``receipts``: send HOST_RECEIPT each tick, for whatever records the bus; a lockstep
        run that records no trace has nothing to read them (the emulator ignores them)."""
        self.s = settings
        self.plant = plant
        self.cycle = cycle
        self.scenario = scenario
        self.drivers = drivers or host_drivers(settings)
        protocol = self.drivers.codec.protocol
        # a protocol without the emulator's fault-injection frame injects nothing, as a real bench
        self.harness = Harness(protocol) if inject and protocol.has(CONTROL_FRAME) else None
        self._n_commands = len(self.drivers.mapping.command_frames)
        self._receipts = receipts
        self.supervisor = Supervisor(settings.supervisor, settings.dt)
        self.duration = min(duration, cycle.duration) if duration else cycle.duration
        self.emu = EmulationState()
        self.vs = 0.0
        self.k_run: int | None = None
        self.inputs: list[tuple[int, Input]] = []   # (tick, input): what step() was given
        self.bringup: dict | None = None  # what configured a CiA 402 load before tick 0 (not replayed)
        self.events: list[tuple[int, str]] = []   # (tick, text): the run's log
        self._next_event = 0
        # trace time of the next scenario event (inf: none left): step() tests only this
        self._next_event_t = scenario.events[0].t if scenario.events else math.inf
        self._ftc = scenario.detected     # detected: the drive may reconfigure from the start
        self._mode = Mode.INIT
        # open phases the drive reports that no event of the scenario opens: the bench was
        # changed from outside the run (a stranger's BENCH_CTRL, a real phase failure)
        planned = 0
        for e in scenario.events:
            planned |= scenario.open_mask_at(e.t)
        self._unplanned = ~planned
        self.unplanned_phases = 0
        self._unplanned_from = 0
        # the operator console's (hil.host.inputs OPERATOR_KINDS): the cycle's clock runs from
        # (_k0, _t0) at _time_scale; a manual throttle's target and its rate-limited reference
        # (nan: start from this tick's cycle reference); the open-phase mask last injected
        self._k0, self._t0, self._time_scale = 0, 0.0, 1.0
        self._sea_margin = 1.0
        self._throttle: float | None = None
        self._w_manual: float | None = None
        self._mask = 0
        self._estop = self._estopped = False
        self._operator_frames: list[can.Message] = []   # the operator's injections, to send

    # -----------------------------------------------------------------------------------------
    def step(self, k: int, frames: Iterable, inputs: tuple[Input, ...] = ()) -> TickOutput:
        s, emu_p = self.s, self.s.emulation
        drivers = self.drivers
        receive = drivers.receive
        for msg in frames:
            receive(msg, k)
        # the controllers' live records (feedback() would copy them into frozen snapshots)
        d, ld = drivers.drive, drivers.load
        dv, lv = d.si, ld.si
        omega = dv.get("speed", 0.0)
        motor_torque = dv.get("torque", 0.0)

        running = self._mode == _RUN
        t_cycle = self._t0 + (k - self._k0) * s.dt * self._time_scale \
            if self.k_run is not None else 0.0
        if inputs:
            inputs = self._take(k, inputs, t_cycle)
        if running and t_cycle >= self.duration:
            inputs = (*inputs, *_CYCLE_END)

        # ship plant and eq. 39 at the measured shaft speed
        tp, qp, rt, j = self.plant.forces(omega, self.vs)
        rt *= self._sea_margin
        emu, tl, acted = emulation_step(emu_p, self.emu, s.dt, omega, qp, motor_torque)
        wanted = emu.wanted
        w_ref = self.cycle.reference(t_cycle) if running else 0.0
        if self._w_manual is not None and running:
            w_ref = self._manual_ref(k, w_ref)
        finite = all(map(math.isfinite, (tp, qp, rt, tl, wanted, w_ref, omega, motor_torque)))

        if dv.get("open_phase_mask", 0) & self._unplanned:
            self._phases_not_planned(k, dv["open_phase_mask"] & self._unplanned)
        d_age, l_age = d.age(k), ld.age(k)
        d_state, l_state = dv.get("state"), lv.get("state")
        obs = Observation(
            drive_seen=d_age is not None, drive_age=_fresh_age(d_age, d.answered_tick, k),
            drive_healthy=d_state in _HEALTHY_DRIVE or d_state is None
            or self._estopped and d_state == "ESTOP",
            load_seen=l_age is not None, load_age=_fresh_age(l_age, ld.answered_tick, k),
            load_healthy=l_state in _HEALTHY_DRIVE or l_state is None
            or self._estopped and l_state == "ESTOP",
            omega=omega, tl_request=wanted if running else 0.0, finite=finite)
        dec = self.supervisor.step(k, obs, inputs)
        mode = dec.mode
        if mode != self._mode:
            self._on_mode(k, dec)

        out: list[can.Message] = []
        if self._operator_frames:
            out, self._operator_frames = self._operator_frames, []
        if dec.cycle_running:
            self.emu = emu
            if acted and emu.guard_ticks == 1:
                self.events.append((k, f"TL guard acted first: wanted {wanted:.3f} N·m, sent {tl:.3f} N·m"))
            self.vs = self.plant.ship_speed_step(self.vs, tp, rt, s.dt)
            if t_cycle >= self._next_event_t:
                self._scenario_events(k, t_cycle, out)
        else:
            tl = 0.0
            self.emu = _IDLE
            if mode == _STOPPING:
                self.vs = self.plant.ship_speed_step(self.vs, tp, rt, s.dt)  # the ship coasts
        cap = dec.speed_ref_cap
        speed_ref = max(-cap, min(cap, w_ref))
        if mode == _STOPPING:
            speed_ref = math.copysign(cap, omega)
        if dec.zero_tl:
            tl = 0.0
        if inputs and any(i.kind is Kind.LEAVE for i in inputs):
            out = self._leave(k)         # instead of the tick's own frames
        else:
            out[:0] = self._command(k, speed_ref, tl, dec)
            if self._estop:
                self._estop = False
                out += drivers.estops("OPERATOR")
            elif dec.estop:
                out += drivers.estops(ESTOP_REASONS.get(dec.code, "UNSPECIFIED"))
            elif self._mode == _FAULT and mode != _FAULT:  # the encoder refused a value
                out += drivers.estops(ESTOP_REASONS.get(self.supervisor.code, "UNSPECIFIED"))
        if self._receipts:                 # which frames this tick drained, for bus recorders
            receipt = drivers.receipt(k)
            if receipt is not None:
                out.insert(self._n_commands, receipt)   # right after the command frame(s)
        out += drivers.link_frames(k)      # another protocol's (CiA 402: RPDO, SYNC), last

        row = None
        if k % s.signals_every == 0:
            k_inv = 1.0 / emu_p.k
            row = (t_cycle, rad_s_to_rpm(w_ref), rad_s_to_rpm(omega), math.nan, motor_torque * k_inv,
                   m_s_to_kt(self.vs), qp, tp, rt, rt * self.vs, omega * qp, j,
                   tl, lv.get("torque", math.nan), lv.get("i_a", math.nan), motor_torque,
                   int(mode),
                   emu.guard_ticks)
        return TickOutput(out, row, mode)

    # -----------------------------------------------------------------------------------------
    def _command(self, k: int, speed_ref: float, tl: float, dec: Decision) -> list[can.Message]:
        """The command frame(s); a value the DBC cannot carry is never sent: the host faults
        instead."""
        try:
            return self.drivers.commands(k, speed_ref, tl, dec.drive_enable, dec.load_enable,
                                         self._ftc and dec.drive_enable)
        except EncodeError as exc:
            if self.supervisor.mode != Mode.FAULT:
                self.events.append((k, f"{self._mode.name} → FAULT: value outside the bench "
                                       f"protocol: {exc}"))
            self.supervisor.fail(k, Reason.ENCODE_REFUSED, f"value outside the bench protocol: {exc}")
            self._mode = Mode.FAULT
            return self.drivers.commands(k, 0.0, 0.0, False, False, False)

    def _take(self, k: int, inputs: tuple[Input, ...], t_cycle: float) -> tuple[Input, ...]:
        """Keep this tick's inputs (for the manifest), say them in the run's log and act on the
        operator's; returns the supervisor's (an ESTOP is its stop-at-once)."""
        out = []
        for i in inputs:
            self.inputs.append((k, i))
            if i.kind in _INPUT_EVENT:
                self.events.append((k, _INPUT_EVENT[i.kind] + i.text))
            if i.kind in OPERATOR_KINDS:
                refused = self._operate(k, i, t_cycle)
                if refused:
                    self.events.append((k, f"refused: {i.kind.value} {i.name} {i.value}: {refused}"))
                if i.kind is Kind.ESTOP:
                    out.append(Input(Kind.STOP_NOW, i.reason, i.text))
            else:
                out.append(i)
        return tuple(out)

    def _operate(self, k: int, i: Input, t_cycle: float) -> str:
        """One operator input (the console validated it; this checks again): "" or why it
        was refused."""
        kind, v, running = i.kind, i.value, self._mode == _RUN
        c = self.s.console
        if kind is Kind.ESTOP:
            # the console's ESTOP also went on the bus: a controller in ESTOP is obeying it
            self._estop = self._estopped = True
        elif kind is Kind.THROTTLE:
            if v is None:
                if self._throttle is not None:
                    self.events.append((k, "throttle given back to the cycle"))
                self._throttle = None
            elif not running:
                return f"not in RUN (mode {self._mode.name})"
            elif not abs(v) <= c.throttle_max_rpm:
                return f"outside ±{c.throttle_max_rpm:g} rpm"
            else:
                if self._throttle is None:
                    self.events.append((k, f"manual throttle: {v:g} rpm"))
                    self._w_manual = math.nan
                self._throttle = rpm_to_rad_s(v)
        elif kind is Kind.PARAM:
            why = c.refuse(i.name, v)
            if why:
                return why
            if i.name == "time_scale":   # the cycle's clock goes on from where it is
                if self.k_run is not None:
                    self._k0, self._t0 = k, t_cycle
                self._time_scale = v
            elif i.name == "sea_margin":
                self._sea_margin = v
            elif i.name == "derivative_tau_s":
                self.s = dataclasses.replace(self.s, emulation=dataclasses.replace(
                    self.s.emulation, derivative_tau=v))
            self.events.append((k, f"parameter {i.name} = {v:g}"))
        elif kind is Kind.PHASE:
            if not running:
                return f"not in RUN (mode {self._mode.name})"
            if i.name not in ("open", "close") or v not in (1, 2, 3, 4, 5):
                return "expected open/close of phase 1 to 5"
            if self.harness is None:     # a real bench: the operator's mark only
                self.events.append((k, f"mark: {i.name} phase {v:g} (real bench: not injected)"))
                return ""
            bit = 1 << (int(v) - 1)
            self._mask = self._mask | bit if i.name == "open" else self._mask & ~bit
            self._unplanned &= ~bit          # the operator's own fault, not the bench changed
            self._operator_frames.append(self.harness.phase_mask(self._mask))
            self.events.append((k, f"inject: open-phase mask {self._mask:05b} (operator)"))
        elif kind is Kind.FTC:
            self._ftc = bool(v)
            self.events.append((k, "fault-tolerant references " + ("on" if v else "off") +
                                " (operator)"))
        return ""

    def _manual_ref(self, k: int, w_cycle: float) -> float:
        """The manual throttle's reference: towards its target (or, given back, towards the
        cycle's) at the console's rate; the cycle's again once it is reached."""
        w = self._w_manual
        if w != w:                       # nan: manual from this tick, where the cycle is
            w = w_cycle
        target = w_cycle if self._throttle is None else self._throttle
        step = self.s.console.throttle_step
        if self._throttle is None and abs(target - w) <= step:
            self._w_manual = None
            return w_cycle
        w += max(-step, min(step, target - w))
        self._w_manual = w
        return w

    def _leave(self, k: int) -> list[can.Message]:
        """The run's last frames (a LEAVE input): never a torque command left standing — a
        disabled command, and ESTOP SHUTDOWN if the run failed."""
        d = self.drivers
        out = d.commands(k, 0.0, 0.0, False, False, False)
        if self.failed or self._mode == Mode.FAULT:
            out += d.estops("SHUTDOWN")
        return out                       # step() adds the link's frames (a quick stop if failed)

    def _phases_not_planned(self, k: int, mask: int) -> None:
        """The drive reports phases open that the scenario does not open: an event, a failed run
        and a note in its reason (a run on a bench changed from outside is not the one asked)."""
        if not self.unplanned_phases:
            self._unplanned_from = k
        self.unplanned_phases |= mask
        self._unplanned &= ~mask
        self.events.append((k, f"drive reports phase(s) {_phases(mask)} open, which the "
                               f"scenario does not open"))

    def _on_mode(self, k: int, dec: Decision) -> None:
        """The supervisor changed mode (step() calls this only then)."""
        text = f"{self._mode.name} → {dec.mode.name}"
        if dec.reason and dec.mode in (Mode.STOPPING, Mode.SAFE, Mode.FAULT):
            if self._mode in (_RUN, Mode.ARMED):
                self.supervisor.reason = self._why_lost(k, dec.code, dec.reason)
            text += f": {self.supervisor.reason}"
        self.events.append((k, text))
        if dec.mode == Mode.RUN:
            self.k_run = self._k0 = k
        else:
            self._throttle = self._w_manual = None
        self._mode = dec.mode

    def _why_lost(self, k: int, code: Reason, reason: str) -> str:
        """``reason``, and for a lost controller whether its frames stopped coming or kept
        coming and were dropped (a drive reporting speeds the shaft cannot reach is alive)."""
        d = self.drivers
        load_text = getattr(d.load, "fault_text", None)     # a CiA 402 load says its own
        if code == Reason.LOAD_FAULT and load_text is not None and load_text():
            return load_text()
        for ctl, lost in ((d.drive, Reason.DRIVE_LOST), (d.load, Reason.LOAD_LOST)):
            if code == lost and hasattr(ctl, "why_lost"):
                return ctl.why_lost(k, reason)
            if code == lost and ctl.main is not None:
                rejected = d.receiver.last_rejected.get(ctl.main)
                if rejected is None or (ctl.main_tick is not None and rejected[1] <= ctl.main_tick):
                    return f"{reason}, none arrived since"
                verdict, tick = rejected
                return f"{reason}, frames arrived but were dropped (the last at tick {tick}: " \
                       f"{verdict.value})"
        return reason

    def _scenario_events(self, k: int, t_cycle: float, out: list) -> None:
        events = self.scenario.events
        mask = None
        while self._next_event < len(events) and events[self._next_event].t <= t_cycle:
            e = events[self._next_event]
            self._next_event += 1
            if e.reconfigure is not None:
                self._ftc = e.reconfigure
                self.events.append((k, "fault-tolerant references " + ("on" if e.reconfigure else "off")))
                continue
            if self.harness is None:
                continue
            if e.open_phases or e.close_phases:
                mask = self._mask = self.scenario.open_mask_at(e.t)
                self.events.append((k, f"inject: open-phase mask {mask:05b}"))
            else:
                out.append(self.harness.comm_fault(e.comm, e.target, e.value, e.duration))
                self.events.append((k, f"inject: {e.comm} on {e.target}"))
        if mask is not None:
            out.append(self.harness.phase_mask(mask))
        self._next_event_t = (events[self._next_event].t if self._next_event < len(events)
                              else math.inf)

    # -----------------------------------------------------------------------------------------
    def cycle_time(self, k: int) -> float:
        """The cycle's clock at tick ``k`` as step() reckons it (0 before RUN)."""
        if self.k_run is None:
            return 0.0
        return self._t0 + (k - self._k0) * self.s.dt * self._time_scale

    @property
    def manual_ref(self) -> float | None:
        """The manual throttle's reference, rad/s (None: the cycle's)."""
        w = self._w_manual
        return None if w is None or w != w else w

    @property
    def live(self) -> dict:
        """The live parameters' values now (hil.host.config.LIVE_PARAMETERS)."""
        return {"sea_margin": self._sea_margin, "time_scale": self._time_scale,
                "derivative_tau_s": self.s.emulation.derivative_tau}

    @property
    def ftc(self) -> bool:
        return self._ftc

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def done(self) -> bool:
        return self._mode in (Mode.SAFE, Mode.FAULT)

    @property
    def failed(self) -> bool:
        return self.supervisor.failed or bool(self.unplanned_phases)

    @property
    def reason(self) -> str:
        if not self.unplanned_phases:
            return self.supervisor.reason
        note = f"bench changed from outside the run: phase(s) {_phases(self.unplanned_phases)} " \
               f"open, not by the scenario (from tick {self._unplanned_from})"
        return f"{self.supervisor.reason}; {note}" if self.supervisor.reason else note

    @property
    def code(self) -> Reason:
        return self.supervisor.code


def data_age(fb, k: int) -> int:
    """Ticks since a controller's last good feedback — or, when that feedback arrived late,
    since the command it answers was due (a steadily delayed stream is as stale as its delay;
    an answer to the previous tick's command is fresh)."""
    return _fresh_age(fb.age, fb.answered_tick, k)


def _fresh_age(age: int | None, answered_tick: int | None, k: int) -> int:
    """:func:`data_age` from a controller's main-frame age and answered tick."""
    if age is None:
        return 1 << 30
    if answered_tick is None:
        return age
    return max(age, k - 1 - answered_tick)


def _phases(mask: int) -> str:
    """Phase numbers of an open-phase mask (bit 0 = phase 1), as scenario markers write them."""
    return "+".join(str(i + 1) for i in range(mask.bit_length()) if mask >> i & 1)
