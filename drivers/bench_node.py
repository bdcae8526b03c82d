"""The bench's end of the link, for the bench emulator: pure, no bus I/O.

The emulator process owns the bus; per received frame it calls ``node.receive(msg, tick)``,
which classifies it with the same reception rules as the host and, for good frames only, calls
the hooks ``on_command``, ``on_estop``, ``on_bench_ctrl`` (override them, or read
``node.command`` / ``node.estop_reason`` / ``node.take_controls()``). It answers each command with
``node.answer(...)``, which builds DRIVE_FB and LOAD_FB, and DRIVE_FB2 when that command's tick is
a multiple of DRIVE_FB2's ``CycleTicks``, each with this node's own counters and CRCs.

Values are SI; the DBC's units come from its unit strings (:mod:`drivers.si`).
"""

from __future__ import annotations

from dataclasses import dataclass

import can

from drivers.codec import Codec, Values
from drivers.dbc import Protocol, load_protocol
from drivers.node import Node
from drivers.si import si_factor


@dataclass(frozen=True)
class HostCommand:
    tick: int            # HOST_CMD Tick as sent (host tick modulo 2^16)
    received_tick: int   # the emulator's tick when it arrived
    speed_ref: float     # rad/s
    tl: float            # N·m
    drive_enable: bool
    load_enable: bool
    ftc_enable: bool


@dataclass(frozen=True)
class BenchControl:
    received_tick: int
    comm_fault: str | int          # name from the DBC value table (NONE, DROP, DELAY...)
    comm_target: str | int         # NONE, DRIVE, LOAD, BOTH
    comm_param: int
    comm_duration: int             # ticks, 0 = until cleared
    open_phase_mask: int | None    # None: leave the phases as they are


# the feedback frames' signals in the order drive_fb, drive_fb2 and load_fb take them
_FEEDBACK_ORDER = {
    "DRIVE_FB": ("State", "TickEcho", "OpenPhaseMask", "FtcActive", "ShaftSpeed", "MotorTorque"),
    "DRIVE_FB2": ("TickEcho", "IqMain", "IqSec", "DcBusVoltage", "WindingTemp"),
    "LOAD_FB": ("State", "TickEcho", "ArmatureCurrent", "ArmatureVoltage", "LoadTorque")}


def _name(spec, signal, raw):
    return spec.signal(signal).choices.get(int(raw), int(raw))


class BenchNode(Node):
    """Stands in for the DRIVE and LOAD nodes of the bench DBC."""

    def __init__(self, protocol: Protocol | None = None):
        protocol = protocol if protocol is not None else load_protocol()
        codec = Codec(protocol)
        consumes = [f.name for f in protocol.frames if {"DRIVE", "LOAD"} & set(f.receivers)]
        sends = [f.name for f in protocol.frames if {"DRIVE", "LOAD"} & set(f.senders)]
        super().__init__(codec, consumes=consumes, sends=sends)
        self._k = {  # DBC value → SI factors, by unit string
            (f, s.name): si_factor(s.unit, f"{f}.{s.name}")
            for f in consumes + sends for s in codec[f].spec.signals}
        self._fb2_period = max(codec["DRIVE_FB2"].spec.cycle_ticks, 1)
        self.command: HostCommand | None = None
        self.estop_reason: str | int | None = None
        self._controls: list[BenchControl] = []
        self.version_asked = False
        self._codes: dict[tuple[str, str], dict[str, int]] = {}
        # the feedback frames, sent every tick: encoders for their values in SI, in the order
        # of the methods below
        self._send = {frame: self._sender(frame, order, {s: self._k[frame, s] for s in order})
                      for frame, order in _FEEDBACK_ORDER.items()}

    # -- reception hooks ---------------------------------------------------------------------
    def _on_good(self, frame: str, values: Values, tick: int) -> None:
        if frame == "HOST_CMD":
            k = self._k
            self.on_command(HostCommand(
                tick=int(values["Tick"]), received_tick=tick,
                speed_ref=values["SpeedRef"] * k[frame, "SpeedRef"],
                tl=values["LoadTorqueRef"] * k[frame, "LoadTorqueRef"],
                drive_enable=bool(values["DriveEnable"]), load_enable=bool(values["LoadEnable"]),
                ftc_enable=bool(values["FtcEnable"])))
        elif frame == "ESTOP":
            self.on_estop(_name(self.codec[frame].spec, "Reason", values["Reason"]), tick)
        elif frame == "VERSION_REQ":
            self.version_asked = True
        elif frame == "BENCH_CTRL":
            spec = self.codec[frame].spec
            self.on_bench_ctrl(BenchControl(
                received_tick=tick,
                comm_fault=_name(spec, "CommFault", values["CommFault"]),
                comm_target=_name(spec, "CommTarget", values["CommTarget"]),
                comm_param=int(values["CommParam"]), comm_duration=int(values["CommDuration"]),
                open_phase_mask=int(values["OpenPhaseMask"]) if values["ApplyPhaseMask"] else None))

    def on_command(self, cmd: HostCommand) -> None:
        """Hook: a good HOST_CMD. Default: keep it as ``self.command``."""
        self.command = cmd

    def on_estop(self, reason: str | int, tick: int) -> None:
        """Hook: a good ESTOP. Default: latch ``self.estop_reason`` (the emulator clears it)."""
        self.estop_reason = reason

    def on_bench_ctrl(self, ctrl: BenchControl) -> None:
        """Hook: a good BENCH_CTRL. Default: queue it for :meth:`take_controls`."""
        self._controls.append(ctrl)

    def take_controls(self) -> list[BenchControl]:
        out = self._controls
        if out:
            self._controls = []
        return out

    # -- transmission ------------------------------------------------------------------------
    def drive_fb(self, cmd_tick: int, speed: float, torque: float, state: str | int,
                 open_phase_mask: int, ftc_active: bool) -> can.Message:
        """DRIVE_FB answering the HOST_CMD whose Tick was ``cmd_tick`` (speed rad/s, torque N·m)."""
        return self._send["DRIVE_FB"](self._code("DRIVE_FB", "State", state), cmd_tick & 0xFF,
                                      open_phase_mask, int(bool(ftc_active)), speed, torque)

    def drive_fb2(self, cmd_tick: int, iq_main: float, iq_sec: float, v_dc: float,
                  winding_temp: float) -> can.Message:
        """DRIVE_FB2 (currents A, DC-bus voltage V, winding temperature °C)."""
        return self._send["DRIVE_FB2"](cmd_tick & 0xFF, iq_main, iq_sec, v_dc, winding_temp)

    def load_fb(self, cmd_tick: int, i_a: float, v_a: float, torque: float,
                state: str | int) -> can.Message:
        """LOAD_FB (armature current A, armature voltage V, load torque N·m)."""
        return self._send["LOAD_FB"](self._code("LOAD_FB", "State", state), cmd_tick & 0xFF,
                                     i_a, v_a, torque)

    def version_answers(self, protocol_version: int) -> list[can.Message]:
        """DRIVE_VERSION and LOAD_VERSION, each controller saying which protocol it speaks."""
        return [self._frame(name, {"Protocol": protocol_version})
                for name in ("DRIVE_VERSION", "LOAD_VERSION")]

    def fb2_due(self, cmd_tick: int) -> bool:
        """Whether the answer to the command with Tick ``cmd_tick`` includes DRIVE_FB2."""
        return cmd_tick % self._fb2_period == 0

    def answer(self, cmd_tick: int, drive: dict, load: dict, drive_slow: dict) -> list[can.Message]:
        """The frames answering one command: DRIVE_FB, LOAD_FB, and DRIVE_FB2 when due.

        ``drive``, ``load`` and ``drive_slow`` are the keyword arguments of :meth:`drive_fb`,
        :meth:`load_fb` and :meth:`drive_fb2` without ``cmd_tick``.
        """
        frames = [self.drive_fb(cmd_tick, **drive), self.load_fb(cmd_tick, **load)]
        if self.fb2_due(cmd_tick):
            frames.append(self.drive_fb2(cmd_tick, **drive_slow))
        return frames

    def _code(self, frame: str, signal: str, state: str | int) -> int:
        if isinstance(state, str):
            codes = self._codes.get((frame, signal))
            if codes is None:  # the DBC's value table turned round once per signal
                codes = {v: k for k, v in self.codec[frame].spec.signal(signal).choices.items()}
                self._codes[frame, signal] = codes
            if state not in codes:
                raise ValueError(f"{frame}.{signal}: unknown state {state!r} "
                                 f"(known: {', '.join(codes)})")
            return codes[state]
        return state
