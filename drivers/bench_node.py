"""The bench's end of the link, for the bench emulator: pure, no bus I/O.

The emulator process owns the bus; per received frame it calls ``node.receive(msg, tick)``,
which classifies it with the same reception rules as the host and, for good frames only, calls
the hooks ``on_command``, ``on_estop``, ``on_bench_ctrl`` (override them, or read
``node.command`` / ``node.estop_reason`` / ``node.take_controls()``). It answers each command with
``node.answer(...)``: every feedback frame of the mapping that is due at that command's tick
(each frame every ``CycleTicks`` ticks, every tick when the DBC gives none), each with this
node's own counters and CRCs.

Frames are read and built by a driver mapping (:mod:`enps_drivers.mapping`, the bench DBC's own by
default), the same file the host drives the bench through: the node speaks whatever protocol
the host speaks. A command spread over several frames is complete when the last of them (in
the mapping's order, which is the host's sending order) arrives; the others keep their last
good values, as a controller keeps its last setpoint. Without a tick in the command, the node
counts the commands itself (for the frames' periods). VERSION_REQ and BENCH_CTRL are the bench
protocol's bring-up and test frames, served when the DBC has them.

Values are SI; the DBC's units come from its unit strings (:mod:`enps_drivers.si`).

A command and its answers pass here every tick, so the node is kept allocation-light: what a
frame's values become is worked out once per frame at construction (each feedback frame's
sender is Python source generated from its plan, like the codec's packers), and a command is a
NamedTuple.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, NamedTuple

import can

from enps_drivers.codec import Codec, Values
from enps_drivers.dbc import COUNTER_SIGNAL
from enps_drivers.faults import CONTROL_FRAME
from enps_drivers.generated import define
from enps_drivers.mapping import DIMENSIONLESS, DriverMapping, load_mapping
from enps_drivers.node import Node

VERSION_QUERY = "VERSION_REQ"
VERSION_ANSWERS = ("DRIVE_VERSION", "LOAD_VERSION")
_OFF = {"speed_ref": 0.0, "tl": 0.0, "drive_enable": False, "load_enable": False,
        "ftc_enable": False}          # a command value whose frame has not arrived yet


class HostCommand(NamedTuple):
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


def _name(spec, signal, raw):
    return spec.signal(signal).choices.get(int(raw), int(raw))


class BenchNode(Node):
    """Stands in for the controllers a driver mapping talks to (see the module docstring)."""

    def __init__(self, mapping: DriverMapping | None = None):
        self.mapping = m = mapping if mapping is not None else load_mapping()
        protocol = m.protocol
        codec = Codec(protocol)
        feedback = tuple(dict.fromkeys(m.frames_of("drive") + m.frames_of("load")))
        extra_in = tuple(f for f in (VERSION_QUERY, CONTROL_FRAME) if protocol.has(f))
        self._versions = tuple(f for f in VERSION_ANSWERS if protocol.has(f))
        self.consumes = m.command_frames + m.frames_of("estop") + extra_in
        super().__init__(codec, consumes=self.consumes, sends=feedback + self._versions)
        self._command_frames = frozenset(m.command_frames)
        self._parts: dict[str, Values] = {}        # command frame -> last good values
        self._sync = m.command_frames[-1]         # its arrival completes a command
        self._tick = next((b for b in m.command if b.domain == "tick"), None)
        self._commands = 0
        self._estop = m.estop[0] if m.estop else None
        # per feedback frame: its period and, per mapped signal, (signal, section, domain,
        # how): how is "echo", a value -> raw code table (states), None (an integer) or the
        # SI factor; the frame's other signals are sent at rest (0 within the DBC range)
        self._period = {f: max(codec[f].spec.cycle_ticks, 1) for f in feedback}
        self._plans = {f: self._frame_plan(f) for f in feedback}
        self._rest = {f: {s.name: _rest(s) for s in codec[f].spec.signals
                          if s.name in codec[f].inputs
                          and s.name not in {p[0] for p in self._plans[f]}} for f in feedback}
        self._fill = {f: self._feedback_sender(f) for f in feedback}
        # (fill, period) of each feedback frame, the fastest first
        self._answers = tuple((self._fill[f], self._period[f])
                              for f in sorted(feedback, key=self._period.get))
        # what each command value is taken from: (frame, signal, domain, dimensionless, to_si)
        self._takes = tuple((b.frame, b.signal, b.domain, b.domain in DIMENSIONLESS, b.to_si)
                            for b in m.command if b.domain != "tick")
        self._command_of = self._command_builder()
        self._frame_of = {(section, b.domain): b.frame for section in ("drive", "load")
                          for b in getattr(m, section)}
        self.command: HostCommand | None = None
        self.estop_reason: str | int | None = None
        self._controls: list[BenchControl] = []
        self.version_asked = False

    def _frame_plan(self, frame: str) -> tuple:
        """What fills ``frame``: its mapped signals, and the tick echo wherever a controller's
        frame has a signal of its echo's name (the host checks them all, enps_drivers.host)."""
        plan = []
        for section in ("drive", "load"):
            bindings = getattr(self.mapping, section)
            plan += [self._plan(section, b) for b in bindings if b.frame == frame]
            echo = next((b for b in bindings if b.domain == "tick_echo"), None)
            if echo is not None and echo.frame != frame and any(b.frame == frame for b in bindings):
                sig = next((s for s in self.codec[frame].spec.signals if s.name == echo.signal), None)
                if sig is not None:
                    plan.append((sig.name, section, "tick_echo", "echo", 1 << sig.length))
        return tuple(plan)

    def _feedback_sender(self, frame: str):
        """``fill(cmd_tick, drive, load) -> can.Message``: :meth:`feedback_values` of ``frame``
        given to its packer positionally, in the plan's order then the signals at rest (source
        generated once from the plan; the packer divides by the SI factors). A plan the packer
        cannot take (a signal filled twice) keeps the dict path."""
        plan, counted = self._plans[frame], bool(self._tx[frame][2])
        rest = {n: v for n, v in self._rest[frame].items() if not (counted and n == COUNTER_SIGNAL)}
        ns = {"_code": _code, "_rest": tuple(rest.values())}
        args, divisors = [], {}
        for i, (signal, section, domain, how, modulus) in enumerate(plan):
            x = f"{section}[{domain!r}]"          # section: "drive" or "load", fill's arguments
            if how == "echo":
                args.append(f"cmd_tick % {modulus!r}")
            elif how is None:
                args.append(f"int({x})")
            elif isinstance(how, dict):
                ns[f"_codes{i}"] = how
                args.append(f"_code({frame!r}, {signal!r}, _codes{i}, {x})")
            else:
                divisors[signal] = how
                args.append(x)
        try:
            ns["_send"] = self._sender(frame, (*(p[0] for p in plan), *rest), divisors)
        except ValueError:
            return lambda cmd_tick, drive, load: self._frame(
                frame, self.feedback_values(frame, cmd_tick, drive, load))
        call = ", ".join((*args, "*_rest"))
        source = f"def fill(cmd_tick, drive, load):\n    return _send({call})\n"
        return define(source, f"<feedback {frame}>", ns)["fill"]

    @staticmethod
    def _plan(section: str, b):
        if b.domain == "tick_echo":
            how = "echo"
        elif b.domain == "state":
            how = {name: raw for raw, name in b.states.items()}
        elif b.domain in DIMENSIONLESS:
            how = None
        else:
            how = b.to_si
        return b.signal, section, b.domain, how, b.modulus

    # -- reception hooks ---------------------------------------------------------------------
    def _on_good(self, frame: str, values: Values, tick: int) -> None:
        if frame in self._command_frames:
            self._parts[frame] = values
            if frame == self._sync:
                self.on_command(self._assemble(tick))
        elif self._estop is not None and frame == self._estop.frame:
            self.on_estop(_name(self.codec[frame].spec, self._estop.signal,
                                values[self._estop.signal]), tick)
        elif frame == VERSION_QUERY:
            self.version_asked = True
        elif frame == CONTROL_FRAME:
            spec = self.codec[frame].spec
            self.on_bench_ctrl(BenchControl(
                received_tick=tick,
                comm_fault=_name(spec, "CommFault", values["CommFault"]),
                comm_target=_name(spec, "CommTarget", values["CommTarget"]),
                comm_param=int(values["CommParam"]), comm_duration=int(values["CommDuration"]),
                open_phase_mask=int(values["OpenPhaseMask"]) if values["ApplyPhaseMask"] else None))

    def _command_builder(self):
        """``command(values, tick) -> HostCommand`` from the one frame a command is carried in
        (with its tick), generated once from the mapping: :meth:`_assemble`'s values without
        its loop. None for a command spread over frames or without a tick (the loop then)."""
        t = self._tick
        if len(self._command_frames) != 1 or t is None:
            return None
        expr = {d: repr(x) for d, x in _OFF.items()}   # what no binding fills
        for _, signal, domain, dimensionless, to_si in self._takes:
            expr[domain] = f"_bool(v[{signal!r}])" if dimensionless \
                else f"v[{signal!r}] * {to_si!r}"
        args = ", ".join(expr[d] for d in HostCommand._fields[2:])
        source = (f"def command(v, tick):\n"
                  f"    return _HostCommand(int(v[{t.signal!r}]), tick, {args})\n")
        return define(source, "<command of the bench node>",
                      {"_HostCommand": HostCommand, "_bool": bool})["command"]

    def _assemble(self, tick: int) -> HostCommand:
        """The command of the frames received so far (SI), its last frame just arrived."""
        if self._command_of is not None:
            self._commands += 1
            return self._command_of(self._parts[self._sync], tick)
        v = dict(_OFF)
        parts = self._parts
        for frame, signal, domain, dimensionless, to_si in self._takes:
            part = parts.get(frame)
            if part is not None:
                raw = part[signal]
                v[domain] = bool(raw) if dimensionless else raw * to_si
        self._commands += 1
        t = self._tick
        sent = int(parts[t.frame][t.signal]) if t is not None else self._commands % 65536
        return HostCommand(sent, tick, v["speed_ref"], v["tl"], v["drive_enable"],
                           v["load_enable"], v["ftc_enable"])

    def on_command(self, cmd: HostCommand) -> None:
        """Hook: a good command. Default: keep it as ``self.command``."""
        self.command = cmd

    def on_estop(self, reason: str | int, tick: int) -> None:
        """Hook: a good ESTOP. Default: latch ``self.estop_reason`` (the emulator clears it)."""
        self.estop_reason = reason

    def on_bench_ctrl(self, ctrl: BenchControl) -> None:
        """Hook: a good BENCH_CTRL. Default: queue it for :meth:`take_controls`."""
        self._controls.append(ctrl)

    def take_controls(self) -> list[BenchControl]:
        out, self._controls = self._controls, []
        return out

    # -- transmission ------------------------------------------------------------------------
    def feedback_frame(self, frame: str, cmd_tick: int, drive: Mapping, load: Mapping) -> can.Message:
        """``frame`` answering the command whose tick was ``cmd_tick``, from the domain values
        (SI) of ``drive`` and ``load`` that the mapping puts in it."""
        return self._fill[frame](cmd_tick, drive, load)

    def feedback_values(self, frame: str, cmd_tick: int, drive: Mapping, load: Mapping) -> dict:
        """The DBC values of :meth:`feedback_frame` (but the counter), as a dict: the
        reference of the generated senders, and the path of a plan they cannot take."""
        values = dict(self._rest[frame])
        given = {"drive": drive, "load": load}
        for signal, section, domain, how, modulus in self._plans[frame]:
            if how == "echo":
                values[signal] = cmd_tick % modulus
                continue
            x = given[section][domain]
            if how is None:
                values[signal] = int(x)
            elif isinstance(how, dict):
                values[signal] = _code(frame, signal, how, x)
            else:
                values[signal] = x if how == 1.0 else x / how
        return values

    def drive_fb(self, cmd_tick: int, speed: float, torque: float, state: str | int,
                 open_phase_mask: int, ftc_active: bool) -> can.Message:
        """The drive's main feedback frame (DRIVE_FB; speed rad/s, torque N·m)."""
        return self.feedback_frame(self._frame_of["drive", "speed"], cmd_tick, dict(
            speed=speed, torque=torque, state=state, open_phase_mask=open_phase_mask,
            ftc_active=ftc_active), {})

    def drive_fb2(self, cmd_tick: int, iq_main: float, iq_sec: float, v_dc: float,
                  winding_temp: float) -> can.Message:
        """The drive's slow feedback frame (DRIVE_FB2; currents A, DC bus V, winding °C)."""
        return self.feedback_frame(self._frame_of["drive", "iq_main"], cmd_tick, dict(
            iq_main=iq_main, iq_sec=iq_sec, v_dc=v_dc, winding_temp=winding_temp), {})

    def load_fb(self, cmd_tick: int, i_a: float, v_a: float, torque: float,
                state: str | int) -> can.Message:
        """The load's feedback frame (LOAD_FB; armature current A and voltage V, torque N·m)."""
        return self.feedback_frame(self._frame_of["load", "torque"], cmd_tick, {}, dict(
            i_a=i_a, v_a=v_a, torque=torque, state=state))

    def version_answers(self, protocol_version: int) -> list[can.Message]:
        """DRIVE_VERSION and LOAD_VERSION, each controller saying which protocol it speaks."""
        return [self._frame(name, {"Protocol": protocol_version}) for name in self._versions]

    def due(self, frame: str, cmd_tick: int) -> bool:
        """Whether the answer to the command with tick ``cmd_tick`` includes ``frame``."""
        return cmd_tick % self._period[frame] == 0

    def answer(self, cmd_tick: int, drive: dict, load: dict, drive_slow: dict | None = None
               ) -> list[can.Message]:
        """The frames answering one command: each feedback frame due at ``cmd_tick``, the
        fastest first (DRIVE_FB, LOAD_FB, and DRIVE_FB2 every tenth on the bench DBC).

        ``drive``, ``load`` and ``drive_slow`` are the keyword arguments of :meth:`drive_fb`,
        :meth:`load_fb` and :meth:`drive_fb2` without ``cmd_tick``; ``drive_slow`` may be
        left out when ``drive`` holds them all (the emulator's every tick).
        """
        if drive_slow:
            drive = {**drive, **drive_slow}
        return [fill(cmd_tick, drive, load) for fill, period in self._answers
                if cmd_tick % period == 0]


def _code(frame: str, signal: str, codes: Mapping[str, int], state: str | int) -> int:
    if isinstance(state, str):
        if state not in codes:
            raise ValueError(f"{frame}.{signal}: unknown state {state!r} "
                             f"(known: {', '.join(codes)})")
        return codes[state]
    return state


def _rest(sig) -> float:
    """A signal no mapped value fills: 0, or the DBC limit nearest to it."""
    lo = sig.minimum if sig.minimum is not None else 0
    hi = sig.maximum if sig.maximum is not None else 0
    return min(max(0, lo), hi)
