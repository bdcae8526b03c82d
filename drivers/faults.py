"""Communication faults the bench emulator injects into its own feedback frames.

The test harness arms a fault with a BENCH_CTRL frame (CommFault, CommTarget, CommParam,
CommDuration in drivers/bench.dbc) or a scenario ``comm`` event. The emulator passes every tick's
outgoing frames through :meth:`FeedbackFaults.process` and puts what comes back on the bus. Pure:
no I/O, no clock; time is the tick index the caller passes.

Each kind damages the target's frames so that the host's reception rules (drivers/README.md,
"Reception rules") file them under the matching class. N is CommParam; "every Nth" counts each
feedback frame's own frames since the fault was armed (N = 0 or 1: every frame):

    DROP            every Nth frame is not sent
    DELAY           every frame is held N ticks, first in first out; what is still held when
                    the fault ends goes out then, in order
    CORRUPT_CRC     every Nth frame has its CRC byte inverted                 → BAD_CRC
    SILENT          nothing is sent (N is ignored)
    REPEAT_COUNTER  every Nth frame has the counter of the last frame sent    → REPEATED_COUNTER
    SKIP_COUNTER    every Nth frame's counter is one step further than due    → SKIPPED_COUNTER
    WRONG_DLC       every Nth frame loses its last byte                       → WRONG_DLC
    OUT_OF_RANGE    every Nth frame has one signal a raw step above its max   → OUT_OF_RANGE
    STALE           every Nth frame is the last frame sent, byte for byte     → REPEATED_COUNTER

Counters: a frame that is not sent, or fails its DLC or CRC check, still used up a counter
value at the sender, so the host files its next frame as SKIPPED_COUNTER: it is counted as a lost
frame, as on a real bus. The three counter kinds instead move the sender's counter (an offset kept
from then on, as in a firmware whose counter slipped), so the frame after them is in sequence
again. Every frame whose bytes change, other than by CORRUPT_CRC and WRONG_DLC, gets a correct CRC.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass

import can

from enps_drivers.errors import ProtocolError

from enps_drivers.codec import Codec, FrameCodec
from enps_drivers.dbc import COUNTER_SIGNAL, CRC_SIGNAL, Protocol, SignalSpec, load_protocol

CONTROL_FRAME = "BENCH_CTRL"
NONE = "NONE"
BOTH = "BOTH"  # the CommTarget entry that means every node of the table
KINDS = ("DROP", "DELAY", "CORRUPT_CRC", "SILENT", "REPEAT_COUNTER", "SKIP_COUNTER",
         "WRONG_DLC", "OUT_OF_RANGE", "STALE")  # what this module can inject
_COUNTER_KINDS = ("REPEAT_COUNTER", "SKIP_COUNTER", "STALE")


@dataclass(frozen=True)
class CommFault:
    """One armed fault; kind and target are names from BENCH_CTRL's value tables."""

    kind: str
    target: str
    param: int         # DELAY: ticks; the others: every Nth frame (0 or 1: every frame)
    duration: int      # ticks from armed_tick; 0: until cleared
    armed_tick: int

    def over(self, tick: int) -> bool:
        return self.duration > 0 and tick >= self.armed_tick + self.duration

    def __str__(self) -> str:
        if self.kind == "DELAY":
            how = f" by {self.param} ticks"
        elif self.kind == "SILENT":
            how = ""
        else:
            how = " every frame" if self.param <= 1 else f" 1 frame in {self.param}"
        end = f"until tick {self.armed_tick + self.duration}" if self.duration else "until cleared"
        return f"{self.kind} {self.target}{how}, from tick {self.armed_tick} {end}"


def _field_max(sig: SignalSpec) -> int:
    return (1 << (sig.length - 1)) - 1 if sig.signed else (1 << sig.length) - 1


def _out_of_range_signal(fc: FrameCodec) -> SignalSpec | None:
    """The signal OUT_OF_RANGE spoils: one whose DBC max leaves a raw step free in its bit field,
    a measured value (a unit, no value table) if the frame has one."""
    room = [s for s in fc.spec.signals
            if s.name not in (CRC_SIGNAL, COUNTER_SIGNAL) and s.little_endian and not s.is_float
            and fc.bounds[s.name][1] < _field_max(s)]
    measured = [s for s in room if s.unit and not s.choices]
    return (measured or room or [None])[0]


class _Stream:
    """One feedback frame the injector can touch, and what it remembers of it."""

    def __init__(self, fc: FrameCodec):
        spec = fc.spec
        if not spec.protected or not spec.signal(COUNTER_SIGNAL).little_endian:
            raise ProtocolError(spec.frame_id, f"{spec.name}: comm faults need an E2E frame "
                                               f"with an Intel-order Counter")
        self.codec = fc
        self.counter = spec.signal(COUNTER_SIGNAL)
        self.modulus = spec.counter_modulus
        self.out_of_range = _out_of_range_signal(fc)
        self.offset = 0                  # added to the node's counter (counter kinds, restart)
        self.restart = False             # the next frame's counter becomes 0
        self.seen = 0                    # frames since the fault was armed
        self.last: can.Message | None = None  # last frame sent with a good DLC and CRC

    def get(self, data, sig: SignalSpec) -> int:
        return int.from_bytes(data, "little") >> sig.start & ((1 << sig.length) - 1)

    def put(self, data, sig: SignalSpec, raw: int) -> bytes:
        """``data`` with ``sig`` set to ``raw`` and the CRC recomputed."""
        mask = (1 << sig.length) - 1
        word = int.from_bytes(data, "little") & ~(mask << sig.start) | (raw & mask) << sig.start
        out = bytearray(word.to_bytes(len(data), "little"))
        out[self.codec.spec.crc_byte] = self.codec.crc(out)
        return bytes(out)


def _message(like: can.Message, data: bytes) -> can.Message:
    return can.Message(arbitration_id=like.arbitration_id, data=data, dlc=len(data),
                       is_extended_id=like.is_extended_id, channel=like.channel,
                       timestamp=like.timestamp, check=False)


def _name(value, known, what: str) -> str:
    name = value.upper() if isinstance(value, str) else value
    if name not in known:
        raise ValueError(f"{what} {value!r}: not one of {', '.join(known)}")
    return name


class FeedbackFaults:
    """The comm-fault injector on the emulator's send path (one fault armed at a time).

    ``active`` is the armed fault (None when cleared or over; ``str()`` describes it for logs);
    ``injected`` counts the frames each kind damaged, held or suppressed.
    """

    def __init__(self, protocol: Protocol | None = None):
        protocol = protocol if protocol is not None else load_protocol()
        codec = Codec(protocol)
        self.active: CommFault | None = None
        self.injected: Counter[str] = Counter()
        self._held: deque[tuple[int, can.Message]] = deque()  # DELAY: (release tick, frame)
        self.kinds: tuple[str, ...] = ()
        self.targets: dict[str, frozenset[int]] = {}
        self._streams: dict[int, _Stream] = {}
        self.out_of_range_signals: dict[str, str] = {}
        if not protocol.has(CONTROL_FRAME):   # another bench's protocol: nothing to inject
            return
        ctrl = protocol.frame(CONTROL_FRAME)
        self.kinds = tuple(str(v) for _, v in sorted(ctrl.signal("CommFault").choices.items()))
        missing = [k for k in self.kinds if k != NONE and k not in KINDS]
        if missing:
            raise ProtocolError(ctrl.frame_id, f"CommFault {', '.join(missing)}: no injector")
        names = [str(v) for _, v in sorted(ctrl.signal("CommTarget").choices.items())]
        nodes = [n for n in names if n in protocol.nodes]
        for name in names:
            if name not in nodes and name not in (NONE, BOTH):
                raise ProtocolError(ctrl.frame_id, f"CommTarget {name}: not a node of the DBC")
            senders = nodes if name == BOTH else [name] if name in nodes else []
            self.targets[name] = frozenset(f.frame_id for n in senders for f in protocol.sent_by(n))
        touched = frozenset().union(*self.targets.values())
        self._streams = {i: _Stream(codec.by_id[i]) for i in sorted(touched)}
        self.out_of_range_signals = {s.codec.name: s.out_of_range.name
                                     for s in self._streams.values() if s.out_of_range}

    # -- arming ------------------------------------------------------------------------------
    def apply_control(self, ctrl, tick: int) -> None:
        """Arm or clear from a decoded BENCH_CTRL (:class:`enps_drivers.bench_node.BenchControl`).

        :raises ValueError: a CommFault or CommTarget code the DBC's value table does not name
        """
        self.arm(ctrl.comm_fault, ctrl.comm_target, ctrl.comm_param, ctrl.comm_duration, tick)

    def arm(self, kind: str, target: str, param: int, duration: int, tick: int) -> None:
        """Arm ``kind`` on ``target`` from ``tick`` (names case-insensitive; NONE clears).

        Replaces the fault armed before; what a DELAY still holds goes out at the next
        :meth:`process`.

        :raises ValueError: an unknown kind or target, a negative param or duration
        """
        kind = _name(kind, self.kinds, "CommFault")
        target = _name(target, self.targets, "CommTarget")
        if param < 0 or duration < 0:
            raise ValueError(f"comm fault param {param} and duration {duration} must be >= 0")
        self._end(tick)
        if kind != NONE and self.targets[target]:
            self.active = CommFault(kind, target, int(param), int(duration), tick)
            for s in self._streams.values():
                s.seen = 0

    def restart(self, target: str = BOTH) -> None:
        """Model a restart of ``target``'s controller: its next frames count again from 0."""
        for frame_id in self.targets[_name(target, self.targets, "CommTarget")]:
            self._streams[frame_id].restart = True

    def _end(self, tick: int) -> None:
        self.active = None
        self._held = deque((tick, msg) for _, msg in self._held)  # released, not lost

    # -- the send path -----------------------------------------------------------------------
    def process(self, frames: list[can.Message], tick: int) -> list[can.Message]:
        """The frames to put on the bus at ``tick``, given the ones the node built for it.

        Call it every tick, with ``[]`` when there is nothing new, so held frames go out on
        time. Frames of other nodes pass unchanged.
        """
        fault = self.active
        if fault is None and not frames and not self._held:   # most ticks' release: nothing
            return frames
        if fault is not None and fault.over(tick):
            self._end(tick)
            fault = None
        if fault is None and not self._held:
            return self._pass(frames)
        hit = self.targets[fault.target] if fault is not None else ()
        out: list[can.Message] = []
        self._release(tick, out)  # frames held from earlier ticks go before this tick's
        for msg in frames:
            stream = self._streams.get(msg.arbitration_id)
            if stream is None:
                out.append(msg)
                continue
            msg = self._shift(stream, msg)
            if msg.arbitration_id in hit:
                self._inject(fault, stream, msg, tick, out)
            else:
                self._send(stream, msg, out)
        return out

    def _pass(self, frames: list[can.Message]) -> list[can.Message]:
        """:meth:`process` with no fault armed and nothing held: every frame goes out as built
        (a counter offset applied), and each stream remembers its last frame."""
        out = []
        streams = self._streams
        for msg in frames:
            s = streams.get(msg.arbitration_id)
            if s is not None:
                if s.offset or s.restart:
                    msg = self._shift(s, msg)
                s.last = msg
            out.append(msg)
        return out

    def _shift(self, s: _Stream, msg: can.Message) -> can.Message:
        """Apply the stream's counter offset (left by a counter kind or a restart)."""
        if s.restart:
            s.restart = False
            s.offset = -s.get(msg.data, s.counter) % s.modulus
        if not s.offset:
            return msg
        counter = (s.get(msg.data, s.counter) + s.offset) % s.modulus
        return _message(msg, s.put(msg.data, s.counter, counter))

    def _send(self, s: _Stream, msg: can.Message, out: list) -> None:
        out.append(msg)
        s.last = msg

    def _release(self, tick: int, out: list) -> None:
        while self._held and self._held[0][0] <= tick:
            msg = self._held.popleft()[1]
            self._send(self._streams[msg.arbitration_id], msg, out)

    def _inject(self, fault: CommFault, s: _Stream, msg: can.Message, tick: int, out: list):
        kind, n = fault.kind, fault.param
        if kind == "DELAY":
            self.injected[kind] += 1
            self._held.append((tick + n, msg))
            self._release(tick, out)  # a delay of 0 lets it through at once
            return
        if kind == "SILENT":
            self.injected[kind] += 1
            return
        s.seen += 1
        sig = s.out_of_range
        if (n > 1 and s.seen % n) or (kind in _COUNTER_KINDS and s.last is None) \
                or (kind == "OUT_OF_RANGE" and sig is None):
            self._send(s, msg, out)  # not this one, or nothing to repeat or spoil
            return
        self.injected[kind] += 1
        data = bytes(msg.data)
        if kind == "CORRUPT_CRC":
            i = s.codec.spec.crc_byte
            out.append(_message(msg, data[:i] + bytes((data[i] ^ 0xFF,)) + data[i + 1:]))
        elif kind == "WRONG_DLC":
            out.append(_message(msg, data[:-1]))
        elif kind == "OUT_OF_RANGE":  # the CRC is good, so the host still takes its counter
            self._send(s, _message(msg, s.put(data, sig, s.codec.bounds[sig.name][1] + 1)), out)
        elif kind in _COUNTER_KINDS:
            previous = s.get(s.last.data, s.counter)
            due = (previous + 2) % s.modulus if kind == "SKIP_COUNTER" else previous
            s.offset = (s.offset + due - s.get(data, s.counter)) % s.modulus
            new = bytes(s.last.data) if kind == "STALE" else s.put(data, s.counter, due)
            self._send(s, _message(msg, new), out)
        # DROP: nothing goes out
