"""Host-side drivers for the drive controller and the DC-load controller. Pure: no I/O, no clock.

The host tick calls, once per tick k::

    for msg in drained_frames:
        host.receive(msg, k)                     # -> Verdict; only good frames are used
    fb = host.feedback(k)                        # SI values, ages, link states
    msg = host.command(k, speed_ref, tl, drive_enable, load_enable, ftc_enable)
    rcpt = host.receipt(k)                       # sent right after the command (None: not mapped)

Domain values are SI (rad/s, N·m, A, V); the conversion to the DBC's units is driven by the DBC
unit strings (:mod:`enps_drivers.si`) through a :class:`~enps_drivers.mapping.DriverMapping` (the bench's
own by default, another bench's from a YAML file). A controller is ``LOST`` when the last good
frame of its main (fastest) feedback frame is older than ``timeout_ticks`` × that frame's period.

The command and the feedback frames pass every tick, so what the mapping makes of them (the
command's arguments, each feedback value's conversion to SI) is generated once as Python
source, like the codec's packers; the dict-based methods stay the reference.
"""

from __future__ import annotations

import enum
from binascii import crc_hqx
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import can

from enps_drivers.errors import ProtocolError

from enps_drivers.codec import Codec, Values
from enps_drivers.generated import define
from enps_drivers.mapping import (COMMAND_VALUES, DRIVE_VALUES, LOAD_VALUES, Binding, DriverMapping,
                             load_mapping)
from enps_drivers.node import Node
from enps_drivers.plausibility import Bound, Compiled, Proportional, Rule, Step
from enps_drivers.receiver import CommandWindow, Verdict

DEFAULT_TIMEOUT_TICKS = 3
# SocketCAN can_id flags (linux/can.h), part of what HOST_RECEIPT.LastDigest covers
_EFF_FLAG, _RTR_FLAG, _ERR_FLAG = 0x80000000, 0x40000000, 0x20000000
_GOOD = Verdict.GOOD


def frame_digest(msg) -> int:
    """HOST_RECEIPT.LastDigest of a frame (``can.Message`` or ``(arbitration_id, data)``):
    CRC-16/CCITT-FALSE of its SocketCAN can_id, 4 bytes big-endian, then its data bytes."""
    if isinstance(msg, tuple):
        can_id, data = msg[0], msg[1]
    else:
        can_id = msg.arbitration_id | (_EFF_FLAG if msg.is_extended_id else 0) \
            | (_RTR_FLAG if msg.is_remote_frame else 0) | (_ERR_FLAG if msg.is_error_frame else 0)
        data = msg.data
    seed = _ID_CRC.get(can_id)
    if seed is None:
        seed = crc_hqx(can_id.to_bytes(4, "big"), 0xFFFF)
        if len(_ID_CRC) < 4096:            # the IDs a host receives: a handful
            _ID_CRC[can_id] = seed
    return crc_hqx(data, seed)


_ID_CRC: dict[int, int] = {}               # can_id -> CRC register after its 4 bytes


class Link(enum.Enum):
    NEVER_SEEN = "never seen"
    OK = "ok"
    LOST = "lost"


@dataclass(frozen=True)
class DriveFeedback:
    """Last good drive feedback in SI; None for a value never received or not mapped."""

    link: Link
    age: int | None               # ticks since the last good main feedback frame
    ages: Mapping[str, int | None]  # per feedback frame
    answered_tick: int | None     # host tick of the HOST_CMD the last main frame answered
    speed: float | None = None    # rad/s
    torque: float | None = None   # N·m, motor electromagnetic torque
    state: str | int | None = None
    open_phase_mask: int | None = None
    ftc_active: bool | None = None
    tick_echo: int | None = None
    iq_main: float | None = None  # A
    iq_sec: float | None = None   # A
    v_dc: float | None = None     # V
    winding_temp: float | None = None  # °C


@dataclass(frozen=True)
class LoadFeedback:
    link: Link
    age: int | None
    ages: Mapping[str, int | None]
    answered_tick: int | None
    i_a: float | None = None      # A, armature current
    v_a: float | None = None      # V, armature voltage
    torque: float | None = None   # N·m applied to the shaft
    state: str | int | None = None
    tick_echo: int | None = None


@dataclass(frozen=True)
class Feedback:
    drive: DriveFeedback
    load: LoadFeedback
    counts: Mapping[Verdict, int]  # reception classes so far (all frames)


class _Controller:
    """What the host knows about one controller: bindings, frames, freshness.

    Good frames are converted once, as they arrive (:meth:`ingest`), so reading the controller
    every tick costs no conversion. The host tick reads the live record directly (``si``,
    :meth:`age`, ``answered_tick``); :meth:`snapshot` is the frozen copy ``feedback()`` returns.
    """

    def __init__(self, bindings: tuple[Binding, ...], codec: Codec, timeout_ticks: int):
        self.bindings = bindings
        self.frames = tuple(dict.fromkeys(b.frame for b in bindings))
        periods = {f: max(codec[f].spec.cycle_ticks, 1) for f in self.frames}
        self.main = min(self.frames, key=lambda f: periods[f]) if self.frames else None
        self.timeout = {f: timeout_ticks * periods[f] for f in self.frames}
        self.echo = next((b for b in bindings if b.domain == "tick_echo"), None)
        self.values: dict[str, Values] = {}     # frame -> last good DBC values
        self.ticks: dict[str, int] = {}         # frame -> tick of last good frame
        # kept by ingest(): domain -> last good value in SI (only values received so far),
        # tick of the last good main frame, host tick of the HOST_CMD that frame answered
        self.si: dict[str, float | int | str | bool] = {}
        self.main_tick: int | None = None
        self.answered_tick: int | None = None
        # per frame: (domain, signal, SI factor) of the scaled values and (domain, signal,
        # function) of those that are converted otherwise (states, flags, integers)
        self._scaled = {f: tuple((b.domain, b.signal, b.to_si) for b in bindings
                                 if b.frame == f and _conversion(b) is None) for f in self.frames}
        self._converted = {f: tuple((b.domain, b.signal, _conversion(b)) for b in bindings
                                    if b.frame == f and _conversion(b) is not None)
                           for f in self.frames}
        self.ingests = {f: self._ingester(f) for f in self.frames}

    def _ingester(self, frame: str):
        """``ingest(values, tick)`` of ``frame`` (:meth:`ingest`'s reference), generated once
        from its bindings: one assignment per value, no loop over them."""
        ns = {"ctl": self, "_values": self.values, "_ticks": self.ticks, "si": self.si}
        lines = ["def ingest(values, tick):", f"    _values[{frame!r}] = values",
                 f"    _ticks[{frame!r}] = tick"]
        lines += [f"    si[{domain!r}] = values[{signal!r}] * {to_si!r}"
                  for domain, signal, to_si in self._scaled[frame]]
        for i, (domain, signal, convert) in enumerate(self._converted[frame]):
            ns[f"_convert{i}"] = convert
            lines.append(f"    si[{domain!r}] = _convert{i}(values[{signal!r}])")
        if frame == self.main:
            lines.append("    ctl.main_tick = tick")
        echo = self.echo
        if echo is not None and frame == echo.frame:
            lines.append(f"    ctl.answered_tick = tick - ((tick - int(values[{echo.signal!r}])) "
                         f"% {echo.modulus!r})")
        return define("\n".join(lines) + "\n", f"<ingest {frame}>", ns)["ingest"]

    def ingest(self, frame: str, values: Values, tick: int) -> None:
        """A good ``frame`` with DBC ``values`` arrived at ``tick``: keep it, in SI (the
        per-frame path calls the generated ``ingests[frame]``, which does the same)."""
        self.values[frame] = values
        self.ticks[frame] = tick
        si = self.si
        for domain, signal, to_si in self._scaled[frame]:
            si[domain] = values[signal] * to_si
        for domain, signal, convert in self._converted[frame]:
            si[domain] = convert(values[signal])
        if frame == self.main:
            self.main_tick = tick
        echo = self.echo
        if echo is not None and frame == echo.frame:
            self.answered_tick = tick - ((tick - int(values[echo.signal])) % echo.modulus)

    def age(self, tick: int) -> int | None:
        """Ticks since the last good main feedback frame (None: never seen)."""
        return None if self.main_tick is None else tick - self.main_tick

    def snapshot(self, cls, tick: int):
        ages = {f: (tick - self.ticks[f]) if f in self.ticks else None for f in self.frames}
        age = self.age(tick)
        if age is None:
            link = Link.NEVER_SEEN
        elif age > self.timeout[self.main]:
            link = Link.LOST
        else:
            link = Link.OK
        return cls(link=link, age=age, ages=MappingProxyType(ages),
                   answered_tick=self.answered_tick, **self.si)


def _unmapped(rule: Rule, mapped: set[str]) -> bool:
    """Whether ``rule`` is on a feedback value (or relates one) that the mapping leaves out;
    a name that is no feedback value at all is a mistake, left for the rule's own check."""
    names = (rule.value, getattr(rule, "of", rule.value))
    known = {f"drive.{d}" for d in DRIVE_VALUES} | {f"load.{d}" for d in LOAD_VALUES}
    return any(n in known and n not in mapped for n in names)


def _conversion(b: Binding):
    """How a DBC value becomes the domain value ``b.domain``: a function, or None for a value
    that is scaled to SI (``raw * b.to_si``)."""
    if b.domain == "state":
        states = b.states
        return lambda raw: states.get(int(raw), int(raw))  # a name where the DBC has one
    if b.domain == "ftc_active":
        return bool
    if b.domain in ("open_phase_mask", "tick_echo"):
        return int
    return None


class HostDrivers(Node):
    """The host's end of the link: builds the command frame, ingests feedback frames.

    :param mapping: domain values ↔ DBC signals (default: the bench DBC's own mapping)
    :param timeout_ticks: a controller whose main feedback is older than this many periods is lost
    :param answers_only: take no feedback before this host's first command (the host tick's
        case: what it drains before its first command cannot answer it). False (the default)
        checks the answers only from the first command on, so a test can feed feedback alone.
    :param plausibility: what the bench can report (:mod:`enps_drivers.plausibility`, SI, values
        named ``"drive.speed"``...); a frame breaking a rule is dropped as IMPLAUSIBLE_VALUE
    """

    def __init__(self, mapping: DriverMapping | None = None,
                 timeout_ticks: int = DEFAULT_TIMEOUT_TICKS, answers_only: bool = False,
                 plausibility: tuple[Rule, ...] = ()):
        if timeout_ticks < 1:
            raise ValueError("timeout_ticks must be at least 1")
        self.mapping = mapping if mapping is not None else load_mapping()
        codec = Codec(self.mapping.protocol)
        self.drive = _Controller(self.mapping.drive, codec, timeout_ticks)
        self.load = _Controller(self.mapping.load, codec, timeout_ticks)
        consumes = tuple(dict.fromkeys(self.drive.frames + self.load.frames))
        sends = self.mapping.command_frames + self.mapping.frames_of("estop") \
            + self.mapping.frames_of("receipt")
        super().__init__(codec, consumes=consumes, sends=sends)
        # what the receipt reports: frames received so far (every class) and the last of them
        self.drained = 0
        self.last_drained = None
        receipt = {b.domain: b for b in self.mapping.receipt}
        self._receipt = (receipt["tick"].frame, receipt["tick"].signal, receipt["tick"].modulus,
                         receipt["drained"].signal, receipt["drained"].modulus,
                         receipt["digest"].signal) if receipt else None
        self._owners = {f: [] for f in consumes}
        for ctl in (self.drive, self.load):
            for f in ctl.frames:
                self._owners[f].append(ctl)
        # per consumed frame, what takes it in: its controllers' generated ingests
        self._ingests = {f: tuple(ctl.ingests[f] for ctl in owners)
                         for f, owners in self._owners.items()}
        self._plans = [self._plan(frame) for frame in self.mapping.command_frames]
        self._single = self._plans[0] if len(self._plans) == 1 else None
        self._send_command = self._command_sender(self._single) if self._single else None
        self._send_receipt = self._sender(self._receipt[0], (self._receipt[1], self._receipt[3],
                                                             self._receipt[5])) \
            if self._receipt else None
        self._estop = self.mapping.estop[0] if self.mapping.estop else None
        self._answers_plausible(timeout_ticks, answers_only)
        for frame, rules in self._compile(plausibility).items():
            self.receiver.check_values(frame, rules)

    def _compile(self, rules: tuple[Rule, ...]) -> dict[str, Compiled]:
        """The rules on the DBC signals of each frame, in DBC units, the wire's resolution
        added (enps_drivers.plausibility)."""
        per_frame: dict[str, tuple[list, list, list]] = {}

        feedback = {"drive": self.mapping.drive, "load": self.mapping.load}

        def signal(value: str):
            section, _, domain = value.partition(".")
            b = next((b for b in feedback.get(section, ()) if b.domain == domain), None)
            if b is None:
                raise ValueError(f"plausibility rule on {value!r}: no such feedback value in "
                                 f"{self.mapping.path.name}")
            return b, self.codec[b.frame].spec.signal(b.signal).scale

        mapped = {f"{section}.{b.domain}" for section, bs in feedback.items() for b in bs}
        for rule in rules:
            if _unmapped(rule, mapped):
                continue             # a value this bench does not report: nothing to check
            b, lsb = signal(rule.value)
            lists = per_frame.setdefault(b.frame, ([], [], []))
            if isinstance(rule, Bound):
                lists[0].append((b.signal, rule.limit / b.to_si + lsb / 2))
            elif isinstance(rule, Step):
                lists[1].append((b.signal, rule.per_tick / b.to_si, lsb))
            elif isinstance(rule, Proportional):
                o, lsb_o = signal(rule.of)
                if o.frame != b.frame:
                    raise ValueError(f"plausibility rule {rule.value!r} ~ {rule.of!r}: "
                                     "the two values are in different frames")
                gain = rule.gain * o.to_si / b.to_si
                lists[2].append((b.signal, o.signal, gain,
                                 rule.tol / b.to_si + lsb + abs(gain) * lsb_o))
            else:
                raise TypeError(f"not a plausibility rule: {rule!r}")
        return {f: Compiled(tuple(a), tuple(b), tuple(c)) for f, (a, b, c) in per_frame.items()}

    def _answers_plausible(self, timeout_ticks: int, answers_only: bool) -> None:
        """Feedback echoing the command tick is taken only as an answer to a command this host
        sent within the link timeout (enps_drivers.receiver, rules 7 and 9). A controller's frames
        carry the echo under the name its mapped echo has."""
        tick = next((b for b in self.mapping.command if b.domain == "tick"), None)
        self._tick_modulus = tick.modulus if tick is not None else None
        self._windows: dict[int, CommandWindow] = {}
        if tick is None:
            return
        for ctl in (self.drive, self.load):
            if ctl.echo is None:
                continue
            window = self._windows.setdefault(ctl.echo.modulus,
                                              CommandWindow(ctl.echo.modulus, timeout_ticks))
            window.armed = window.armed or answers_only
            for f in ctl.frames:
                if any(s.name == ctl.echo.signal for s in self.codec[f].spec.signals):
                    self.receiver.check_answers(f, ctl.echo.signal, window, tick.modulus)

    def note_sent(self, tick: int) -> None:
        """The command of ``tick`` was sent (``command`` and ``command_payloads`` call this; a
        replay of a recording calls it for each recorded command)."""
        if self._tick_modulus is not None:
            value = tick % self._tick_modulus
            for window in self._windows.values():
                window.sent(tick, value)

    def _plan(self, frame: str):
        """Precomputed for one command frame: its constants and (signal, argument index, n) of
        the wrapping counters (n: modulus), the scaled values (n: SI→DBC factor) and, without n,
        the values sent as they are (split so that encoding a tick tests nothing)."""
        order = {name: i for i, name in enumerate(COMMAND_VALUES)}
        wrapped, scaled, plain = [], [], []
        for b in self.mapping.command:
            if b.frame == frame:
                index = order[b.domain]
                if b.modulus is not None:
                    wrapped.append((b.signal, index, b.modulus))
                elif b.to_si != 1.0:
                    scaled.append((b.signal, index, 1.0 / b.to_si))
                else:
                    plain.append((b.signal, index))
        return (frame, dict(self.mapping.constants.get(frame, {})), tuple(wrapped), tuple(scaled),
                tuple(plain))

    def _command_sender(self, plan):
        """``send(tick, speed_ref, tl, drive_enable, load_enable, ftc_enable) -> can.Message``:
        :meth:`_encode` of a plan with its values given to the frame's packer in the plan's
        order instead of a dict (source generated once; the command goes out every tick)."""
        frame, constants, wrapped, scaled, plain = plan
        order = (*constants, *(w[0] for w in wrapped), *(c[0] for c in scaled),
                 *(p[0] for p in plain))
        names = COMMAND_VALUES
        args = [*(f"{names[i]} % {modulus!r}" for _, i, modulus in wrapped),
                *(f"{names[i]} * {factor!r}" for _, i, factor in scaled),
                *(names[i] for _, i in plain)]
        source = f"def command({', '.join(names)}):\n" \
                 f"    return _send(*_fixed, {', '.join(args)})\n"
        ns = {"_send": self._sender(frame, order), "_fixed": tuple(constants.values())}
        return define(source, f"<command {frame}>", ns)["command"]

    # -- transmit ----------------------------------------------------------------------------
    def command_payloads(self, tick: int, speed_ref: float, tl: float, drive_enable: bool,
                         load_enable: bool, ftc_enable: bool) -> list[tuple[int, bytes]]:
        """Every command frame of this tick as ``(arbitration_id, payload)``, counters and CRC set.

        :raises enps_drivers.codec.EncodeError: a value is NaN or outside the DBC range (not sent)
        """
        args = (tick, speed_ref, tl, drive_enable, load_enable, ftc_enable)
        payloads = [self._encode(plan, args) for plan in self._plans]
        self.note_sent(tick)
        return payloads

    def _encode(self, plan, args) -> tuple[int, bytes]:
        frame, constants, wrapped, scaled, plain = plan
        values = dict(constants)
        for signal, index, modulus in wrapped:
            values[signal] = args[index] % modulus
        for signal, index, factor in scaled:
            values[signal] = args[index] * factor
        for signal, index in plain:
            values[signal] = args[index]
        return self._payload(frame, values)

    def commands(self, tick: int, speed_ref: float, tl: float, drive_enable: bool,
                 load_enable: bool, ftc_enable: bool) -> list[can.Message]:
        """Every command frame of tick ``tick``, in the mapping's order (one for the bench's
        own HOST_CMD), counters and CRC filled.

        :raises enps_drivers.codec.EncodeError: a value is NaN or outside the DBC range (not sent)
        """
        if self._single is not None:
            return [self.command(tick, speed_ref, tl, drive_enable, load_enable, ftc_enable)]
        return [can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False,
                            dlc=len(payload), check=False)
                for frame_id, payload in self.command_payloads(
                    tick, speed_ref, tl, drive_enable, load_enable, ftc_enable)]

    def command(self, tick: int, speed_ref: float, tl: float, drive_enable: bool,
                load_enable: bool, ftc_enable: bool) -> can.Message:
        """The HOST_CMD of tick ``tick`` (speed_ref rad/s, tl N·m), counter and CRC filled.

        :raises enps_drivers.codec.EncodeError: a value is NaN or outside the DBC range (not sent)
        """
        if self._single is None:
            raise ProtocolError(None, "this mapping spreads the command over several frames: "
                                      "use command_payloads()")
        msg = self._send_command(tick, speed_ref, tl, drive_enable, load_enable, ftc_enable)
        self.note_sent(tick)
        return msg

    def link_frames(self, tick: int) -> list[can.Message]:
        """Frames of another protocol after the command (enps_drivers.cia402): none here."""
        return []

    def estops(self, reason: str | int = "UNSPECIFIED") -> list[can.Message]:
        """[ESTOP frame], or [] when the mapping has no stop frame (another bench's protocol):
        the disabled command is then the only stop."""
        return [self.estop(reason)] if self._estop is not None else []

    def estop(self, reason: str | int = "UNSPECIFIED") -> can.Message:
        """An ESTOP frame; ``reason`` is a name of the DBC value table or a raw code."""
        if self._estop is None:
            raise ProtocolError(None, f"{self.mapping.path.name}: no estop frame mapped")
        b = self._estop
        code = reason
        if isinstance(reason, str):
            choices = {v: k for k, v in self.codec[b.frame].spec.signal(b.signal).choices.items()}
            if reason not in choices:
                raise ValueError(f"unknown ESTOP reason {reason!r} (known: {', '.join(choices)})")
            code = choices[reason]
        values = dict(self.mapping.constants.get(b.frame, {}))
        values[b.signal] = code
        spec = self.codec[b.frame].spec
        for s in spec.signals:  # an ESTOP frame's other signals are zero unless constant
            if s.name not in values and s.name in self.codec[b.frame].inputs:
                values[s.name] = 0
        return self._frame(b.frame, values)

    def receipt(self, tick: int) -> can.Message | None:
        """HOST_RECEIPT of tick ``tick``: the frames received so far, counted and the last one's
        digest (drivers/bench.dbc). None when the mapping has no receipt."""
        if self._receipt is None:
            return None
        _, _, tick_mod, _, drained_mod, _ = self._receipt
        last = self.last_drained
        return self._send_receipt(tick % tick_mod, self.drained % drained_mod,
                                  0 if last is None else frame_digest(last))

    # -- receive -----------------------------------------------------------------------------
    def receive(self, msg, tick: int) -> Verdict:
        """:meth:`Node.receive`, each frame counted for the receipt, whatever its class."""
        self.drained += 1
        self.last_drained = msg
        reception = self.receiver.classify(msg, tick)   # Node.receive, its hook inlined
        self.last_reception = reception
        verdict = reception.verdict
        if verdict is _GOOD:
            values = reception.values
            for ingest in self._ingests[reception.frame]:
                ingest(values, tick)
        return verdict

    def _on_good(self, frame: str, values: Values, tick: int) -> None:
        for ctl in self._owners[frame]:
            ctl.ingest(frame, values, tick)

    def feedback(self, tick: int) -> Feedback:
        """Everything known at ``tick``: SI values, ages in ticks, link states, class counts."""
        return Feedback(drive=self.drive.snapshot(DriveFeedback, tick),
                        load=self.load.snapshot(LoadFeedback, tick),
                        counts=MappingProxyType(dict(self.receiver.counts)))
