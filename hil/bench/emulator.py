"""The bench emulator: the bench model behind the bench-side CAN node, standing in for the
drive controller, the DC-load controller and their machines.

Command-synchronous, like controllers whose control loop is triggered by the host's sync frame:
each good HOST_CMD is answered at once with feedback sampled at its arrival (the state reached
under the previous command), then the model advances one tick under the new command. The same
object serves the ``bench`` process (over a bus) and ``sil`` (frames handed over in memory), so
both see identical frames.

Safety, as real controller firmware must: an ESTOP latches zero torque and disabled gates until
a HOST_CMD with DriveEnable off; :meth:`watchdog` does the same when the commands stop.
BENCH_CTRL (fault injection) is obeyed only when the emulator was created with
``accept_bench_ctrl`` and is otherwise counted and ignored. Any node on the bus can send one, so
even then only what a scenario may ask is obeyed (:func:`refusal`): at most two open phases, a
comm fault of the scenario format on the drive, the load or both, its value and duration within
the format's bounds, one thing per frame. The rest is refused, counted by reason and logged;
each command obeyed is logged.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import can

from enps_drivers.bench_node import BenchControl, BenchNode, HostCommand
from enps_drivers.codec import EncodeError
from enps_drivers.dbc import protocol_number
from enps_drivers.faults import FeedbackFaults
from enps_drivers.mapping import DriverMapping
from enps_drivers.receiver import Verdict
from hil.bench.model import BenchCommand, BenchFeedback, BenchModel, build_frozen
from hil.bench.profile import BenchParams
from hil.config import build
from hil.errors import ConfigError
from hil.scenario import MAX_OPEN_PHASES, Event
from hil.machines.drive import DriveMode
from hil.machines.dc_machine import LoadMode
from hil.machines.open_phase import OpenPhaseDetector


# what a latched controller reports (DBC State table): ESTOP, or FAULT after a command timeout
_LATCH_STATE = {"ESTOP": "ESTOP", "WATCHDOG": "FAULT"}
_OFF = BenchCommand()             # torque off, gates disabled


@dataclass
class EmulatorCounts:
    commands: int = 0
    estops: int = 0
    bench_ctrl_applied: int = 0
    bench_ctrl_ignored: int = 0
    bench_ctrl_refused: Counter = field(default_factory=Counter)   # by what was asked beyond
    watchdog_trips: int = 0
    unsendable: int = 0
    log: list[tuple[int, str]] = field(default_factory=list)


class Emulator:
    def __init__(self, params: BenchParams, dt: float, accept_bench_ctrl: bool = False,
                 protocol_version: int | None = None, mapping: DriverMapping | None = None,
                 detect_open_phases: bool = False):
        """``mapping``: the host's, the protocol the host speaks (None: the bench DBC's own).
        ``detect_open_phases``: the drive finds open phases from its currents
        (:mod:`hil.machines.open_phase`), reports those it found and reconfigures, when the
        host allows it (FtcEnable), only once it has found one; otherwise it knows the open
        phases at once (ideal detection) and reconfigures when the host asks."""
        self.node = BenchNode(mapping)
        # what VERSION_REQ is answered with: the DBC's own, unless told otherwise (to show a
        # host's bring-up check a controller flashed with another protocol)
        self.protocol_version = protocol_version if protocol_version is not None \
            else protocol_number(self.node.codec.protocol)
        self.model = BenchModel(params, dt)
        self.faults = FeedbackFaults(self.node.codec.protocol)
        self.accept_bench_ctrl = accept_bench_ctrl
        self.state = self.model.reset()
        self.fb: BenchFeedback | None = None
        self.open_mask = 0
        self.latched = ""            # "ESTOP" or "WATCHDOG": torque off until a disabled command
        self.last_command_tick: int | None = None
        self.counts = EmulatorCounts()
        self.detector = OpenPhaseDetector(params.pmsm.pole_pairs, dt) if detect_open_phases \
            else None
        # the host's frames for bus recorders (HOST_RECEIPT: sent by the host, received by no
        # controller): what a controller's receive filter would keep out, neither used nor counted
        self._not_for_bench = frozenset(f.frame_id for f in self.node.codec.protocol.frames
                                        if "HOST" in f.senders and not f.receivers)

    # ---------------------------------------------------------------------------------------
    def handle(self, msg, tick: int) -> list[can.Message]:
        """One received frame at the emulator's ``tick``; returns the frames to send now."""
        if msg.arbitration_id in self._not_for_bench and not msg.is_extended_id:
            return []
        node = self.node
        node.command = None
        verdict = node.receive(msg, tick)
        for ctrl in node.take_controls():
            self._bench_ctrl(ctrl, tick)
        if node.estop_reason is not None:
            self._latch("ESTOP", tick, f"ESTOP received ({node.estop_reason}): torque off, gates disabled")
            node.estop_reason = None
        if node.version_asked:
            node.version_asked = False
            return self.faults.process(node.version_answers(self.protocol_version), tick)
        if verdict is not Verdict.GOOD or node.command is None:
            return self.faults.process([], tick)
        return self.faults.process(self._command(node.command, tick), tick)

    def release(self, tick: int) -> list[can.Message]:
        """Frames whose injected delay has run out by ``tick`` (call once per tick)."""
        return self.faults.process([], tick)

    def watchdog(self, tick: int, timeout_ticks: int) -> None:
        """Latch torque off when no good HOST_CMD came for ``timeout_ticks``."""
        last = self.last_command_tick
        if last is not None and tick - last > timeout_ticks and not self.latched:
            self.counts.watchdog_trips += 1
            self._latch("WATCHDOG", tick, f"no HOST_CMD for {tick - last} ticks: torque off, gates disabled")
            self.state, self.fb = self.model.step(self.state, _OFF, self.open_mask)

    # ---------------------------------------------------------------------------------------
    def _command(self, cmd: HostCommand, tick: int) -> list[can.Message]:
        self.counts.commands += 1
        self.last_command_tick = tick
        if self.latched and not cmd.drive_enable:
            self.counts.log.append((tick, f"{self.latched} latch cleared by a disabled HOST_CMD"))
            self.latched = ""
        frames = self._answer(cmd.tick)
        detector = self.detector
        if self.latched:
            step = _OFF
        else:   # a detecting drive keeps its healthy references until it has found a phase open
            step = build_frozen(BenchCommand, speed_ref=cmd.speed_ref, tl_ref=cmd.tl,
                                drive_enable=cmd.drive_enable, load_enable=cmd.load_enable,
                                ftc_enable=cmd.ftc_enable and (detector is None
                                                               or detector.mask != 0),
                                torque_ref=None)
        self.state, self.fb = self.model.step(self.state, step, self.open_mask)
        if detector is not None:
            found = detector.mask
            if detector.sample(tick, self.model.phase_currents(self.state),
                               self.state.omega) != found:
                self.counts.log.append((tick, f"open-phase mask {detector.mask:05b} detected"))
        return frames

    def _answer(self, cmd_tick: int) -> list[can.Message]:
        fb = self.fb
        if fb is None:  # nothing stepped yet: at rest
            self.state, fb = self.model.step(self.state, _OFF, self.open_mask)
        d, ld = fb.drive, fb.load
        mask = d.open_phase_mask if self.detector is None else self.detector.mask
        latched = _LATCH_STATE.get(self.latched)
        state = latched or ("RUNNING" if d.state != DriveMode.OFF else "READY")
        load_state = latched or ("RUNNING" if ld.state != LoadMode.OFF else "READY")
        try:
            return self.node.answer(
                cmd_tick,
                {"speed": d.speed, "torque": d.torque, "state": state,
                 "open_phase_mask": mask, "ftc_active": d.ftc_active,
                 "iq_main": d.iq_main, "iq_sec": d.iq_sec, "v_dc": d.udc,
                 "winding_temp": d.winding_temp},
                {"i_a": ld.armature_current, "v_a": ld.armature_voltage,
                 "torque": ld.load_torque, "state": load_state})
        except EncodeError as exc:  # a model value the protocol cannot carry: say nothing false
            self.counts.unsendable += 1
            self.counts.log.append((cmd_tick, f"feedback not sendable: {exc}"))
            return []

    def _bench_ctrl(self, ctrl: BenchControl, tick: int) -> None:
        if not self.accept_bench_ctrl:
            self.counts.bench_ctrl_ignored += 1
            return
        why = refusal(ctrl)
        if why:
            self.counts.bench_ctrl_refused[why.split(":")[0]] += 1
            self.counts.log.append((tick, f"BENCH_CTRL refused: {why}"))
            return
        self.counts.bench_ctrl_applied += 1
        if ctrl.open_phase_mask is not None:
            self.open_mask = ctrl.open_phase_mask
            self.counts.log.append((tick, f"BENCH_CTRL: open-phase mask {ctrl.open_phase_mask:05b}"))
        else:
            self.faults.apply_control(ctrl, tick)
            self.counts.log.append((tick, f"BENCH_CTRL: {self.faults.active or 'comm faults cleared'}"))

    def torque_off(self, tick: int, text: str) -> None:
        """Latch torque off and the gates disabled, as firmware does when its bus fails."""
        self._latch("WATCHDOG", tick, text)
        self.state, self.fb = self.model.step(self.state, _OFF, self.open_mask)

    def _latch(self, why: str, tick: int, text: str) -> None:
        if why == "ESTOP":
            self.counts.estops += 1
        if not self.latched:
            self.counts.log.append((tick, text))
        self.latched = why


def refusal(ctrl: BenchControl) -> str:
    """Why a BENCH_CTRL asks for more than a scenario may ("" when it does not), as
    "what: why". A scenario event does one thing: opens or closes phases, leaving at most
    :data:`~hil.scenario.MAX_OPEN_PHASES` open, or arms (or clears) one comm fault of its format
    on the drive, the load or both, within the format's bounds — the scenario's own checks
    (:class:`hil.scenario.Event`) judge the comm fault."""
    if ctrl.open_phase_mask is not None:
        if ctrl.comm_fault != "NONE":
            return f"phases and a comm fault: a mask and {ctrl.comm_fault} in one frame"
        n = bin(ctrl.open_phase_mask).count("1")
        if n > MAX_OPEN_PHASES:
            return f"open phases: {n} asked (mask {ctrl.open_phase_mask:05b}), a scenario " \
                   f"opens at most {MAX_OPEN_PHASES}"
        return ""
    event = {"t": 0.0, "comm": str(ctrl.comm_fault).lower(), "target": str(ctrl.comm_target).lower(),
             "value": ctrl.comm_param, "duration": ctrl.comm_duration}
    try:
        build(Event, event, "BENCH_CTRL")
    except ConfigError as exc:
        return f"{exc.key}: {exc.reason}" if exc.key else exc.reason   # "comm: unknown fault..."
    return ""
