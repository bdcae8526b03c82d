"""From a stream of frames to host ticks: what the host drained at tick k and what it sent.

Two kinds of trace. The host's own recording (:mod:`hil.record`) writes per tick the frames it
drained (``is_rx``) and then the frames it sent (HOST_CMD first): its processing order, taken
as it is (``order="recorded"``). A recorder on the bus (``candump -L``, CANoe, any logger
converted to a python-can format) has no direction and writes in bus order (``order="bus"``);
the host's output is known by the DBC (frames the host does not consume — HOST_CMD,
HOST_RECEIPT, ESTOP, BENCH_CTRL). ``"auto"`` picks recorded when the first HOST_CMD is marked
sent.

On the bus, the frames between HOST_CMD k-1 and HOST_CMD k are not always what the host
drained at tick k: one that arrived after the host's drain and before its command was drained
at k+1. The host's HOST_RECEIPT after each command says which they were: the host's socket
receives in bus order, so of the recorded frames its receive filter passes (the feedback IDs
it consumes, error frames), those up to the ``Drained``-th it counted are its inputs so far,
and the last of them has its ``LastDigest``. The first receipt that counts a frame anchors the
count in the trace (frames recorded before the host's bus opened are not its); each later one
takes the next ``Drained`` − previous frames, all recorded before its command, and checks the
last one's digest. Where the trace cannot say — no receipt, a count it does not hold, another
last frame (the recorder lost frames, or the host's socket did) — :class:`Undecided` names the
tick and why. A mapping without a receipt (another bench's protocol) leaves only the bus order:
the frames between two commands are taken as the second one's drain.

A protocol whose command carries no tick (another bench's) has its commands counted: the first
command frame of the mapping opens a tick, the first in the trace is tick 0 (the host's first),
and neither a lost command nor a duplicate can be told from the trace. Its feedback has no echo
either, so nothing is paired, held or counted late.

k is the HOST_CMD's ``Tick`` unwrapped (16-bit, forward steps only; a repeated or earlier Tick
is a duplicate and is counted, not used). Feedback carries an 8-bit ``TickEcho`` of the command
it answers, which pairs it: an answer to command j belongs to drain j+1 or later; ticks whose
drain lacks an answer to the previous command are counted as unpaired (a lost or late answer).
Without receipts, a feedback frame found *before* the command it answers (a misordered bus
recording) is held until its drain; in the host's own recording it stays where it is, as the
host drained it there. Memory is bounded: one tick of frames plus held early frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Iterator

import can

from enps_drivers.codec import Codec
from enps_drivers.host import frame_digest
from enps_drivers.mapping import DriverMapping, load_mapping
from hil.errors import ProtocolError, TraceError

ORDERS = ("auto", "recorded", "bus")
_GIVE_UP_BAD = 64            # invalid command frames before the first valid one: another DBC


class Undecided(TraceError):
    """The trace cannot say which frames the host drained at tick ``tick`` (``why``)."""

    def __init__(self, tick: int, why: str):
        self.tick, self.why = tick, why
        super().__init__(f"tick {tick}: {why}")

    def __reduce__(self):            # a segment checked in another process brings it back
        return Undecided, (self.tick, self.why)


@dataclass(slots=True)   # one per tick: slots make it cheaper to build and read
class TickGroup:
    k: int
    drained: list                 # frames the host drained at tick k, in order
    sent: list                    # frames it sent at tick k (HOST_CMD first); [] if not recorded
    t: float                      # HOST_CMD timestamp (nan when the command is missing)


@dataclass
class GroupStats:
    order: str = ""
    commands: int = 0             # valid HOST_CMDs (ticks with a recorded command)
    first_tick: int | None = None
    last_tick: int | None = None
    missing: int = 0              # ticks between two commands whose command is not in the trace
    duplicates: int = 0           # HOST_CMDs whose Tick does not move forward
    bad_commands: int = 0         # frames with the command's ID that are not a valid command
    unpaired: int = 0             # ticks whose drain lacks an answer to the previous command
    late: int = 0                 # answers drained more than one tick after their command
    held: int = 0                 # answers found before their command in the file, moved
    orphans: int = 0              # answers to no command of the trace
    before_first: int = 0         # frames before the first command (drained at the first tick)
    after_last: int = 0           # frames after the last command (never drained)
    receipts: int = 0             # HOST_RECEIPTs that decided a tick's drain (bus order)
    not_received: int = 0         # frames the host never received (its receive filter, or
                                  # recorded before its bus opened): bus order with receipts

    def lines(self) -> list[str]:
        span = (f"ticks {self.first_tick}..{self.last_tick}" if self.first_tick is not None
                else "no ticks")
        out = [f"{self.commands:,} commands ({span}), order: {self.order}"]
        if self.receipts:
            out.append(f"drains from {self.receipts:,} host receipts")
        for name in ("missing", "duplicates", "bad_commands", "unpaired", "late", "held",
                     "orphans", "not_received"):
            n = getattr(self, name)
            if n:
                out.append(f"{n:,} {_LABELS[name]}")
        return out


_LABELS = {"missing": "ticks without a recorded command", "duplicates": "duplicate commands",
           "bad_commands": "invalid command frames (bad DLC/CRC)",
           "unpaired": "ticks not paired with an answer to the previous command",
           "late": "answers drained late", "held": "answers found before their command (moved)",
           "orphans": "answers to no command of the trace",
           "not_received": "frames the host did not receive (its receive filter, or before its "
                           "bus opened)"}


class Wire:
    """What grouping needs to know of the protocol, from the host's driver mapping and DBC."""

    def __init__(self, mapping: DriverMapping | None = None):
        self.mapping = m = mapping if mapping is not None else load_mapping()
        self.codec = codec = Codec(m.protocol)
        tick = next((b for b in m.command if b.domain == "tick"), None)
        # the frame that opens a tick: the one with the tick, else the host's first command frame
        self.cmd = codec[tick.frame if tick is not None else m.command_frames[0]]
        self.cmd_id = self.cmd.frame_id
        self.tick_signal = tick.signal if tick is not None else None   # None: commands counted
        self.tick_mod = tick.modulus if tick is not None else 65536
        consumed = set(m.frames_of("drive") + m.frames_of("load"))
        self.host_out = frozenset(f.frame_id for f in m.protocol.frames if f.name not in consumed)
        echo_names = {b.signal for b in m.drive + m.load if b.domain == "tick_echo"}
        self.echo = {}        # frame ID -> (codec, echo signal, modulus)
        self.raw_fields = {}  # frame ID -> (dlc, CRC byte or None, start bit, mask): see _read
        for name in consumed:
            fc = codec[name]
            for s in fc.spec.signals:
                if s.name in echo_names:
                    self.echo[fc.frame_id] = (fc, s.name, int(s.maximum) + 1)
                    self.raw_fields[fc.frame_id] = _raw_field(fc, s)
        spec = self.cmd.spec
        self._tick_field = _raw_field(self.cmd, spec.signal(self.tick_signal)) if tick \
            else (spec.dlc, spec.crc_byte if spec.protected else None, 0, 0)   # reads 0
        self.main_answers = frozenset(
            codec[b.frame].frame_id for b in m.drive + m.load if b.domain == "tick_echo")
        self.receives = frozenset(codec[name].frame_id for name in consumed)  # its receive filter
        receipt = {b.domain: b for b in m.receipt}
        self.receipt_id = None        # no receipt in this mapping: bus order only
        if receipt:
            fc = codec[receipt["tick"].frame]
            self.receipt_id, self.receipt = fc.frame_id, fc
            self._receipt_fields = tuple(
                (receipt[d].signal, _raw_field(fc, fc.spec.signal(receipt[d].signal)))
                for d in ("tick", "drained", "digest"))
            self.drained_mod = receipt["drained"].modulus
            self.receipt_tick_mod = receipt["tick"].modulus

    def command_tick(self, msg: can.Message) -> int | None:
        """The Tick of a valid command frame (right DLC and CRC), else None; 0 for every
        valid one when the protocol carries no tick (group_ticks counts them)."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_fd or msg.is_extended_id:
            return None
        return _read(self.cmd, self._tick_field, self.tick_signal, bytes(msg.data))

    def echo_of(self, msg: can.Message) -> tuple[int, int] | None:
        """(echo, modulus) of a feedback frame with a good DLC and CRC, else None."""
        entry = self.echo.get(msg.arbitration_id)
        if entry is None or msg.is_error_frame or msg.is_remote_frame or msg.is_fd \
                or msg.is_extended_id:
            return None
        fc, signal, modulus = entry
        value = _read(fc, self.raw_fields[msg.arbitration_id], signal, msg.data)
        return None if value is None else (value, modulus)


    def receipt_of(self, msg: can.Message) -> tuple[int, int, int] | None:
        """(tick, drained, digest) of a valid receipt frame (right DLC and CRC), else None."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_fd or msg.is_extended_id:
            return None
        fc, data = self.receipt, bytes(msg.data)
        dlc, crc_byte = self._receipt_fields[0][1][:2]
        if len(data) != dlc or (crc_byte is not None and data[crc_byte] != fc.crc(data)):
            return None
        word = int.from_bytes(data, "little")
        return tuple(word >> start & mask if mask is not None else int(fc.decode(data)[signal])
                     for signal, (_, _, start, mask) in self._receipt_fields)

    def host_receives(self, msg: can.Message) -> bool:
        """Whether the host's receive filter passes ``msg`` (its bus delivers it to the host)."""
        return not msg.is_fd and (msg.is_error_frame or (
            not msg.is_extended_id and msg.arbitration_id in self.receives))


def _raw_field(fc, sig):
    """(dlc, CRC byte, start, mask) to read an unscaled Intel signal straight from the payload;
    mask None when the signal needs the codec (scaled, signed, Motorola)."""
    crc = fc.spec.crc_byte if fc.spec.protected else None
    plain = sig.little_endian and not sig.signed and sig.scale == 1 and sig.offset == 0 \
        and not sig.is_float
    return fc.spec.dlc, crc, sig.start, ((1 << sig.length) - 1) if plain else None


def _read(fc, fields, signal: str, data: bytes) -> int | None:
    """One integer signal of a frame with the right DLC and CRC, else None."""
    dlc, crc_byte, start, mask = fields
    if len(data) != dlc or (crc_byte is not None and data[crc_byte] != fc.crc(data)):
        return None
    if mask is None:
        return int(fc.decode(bytes(data))[signal])
    return int.from_bytes(data, "little") >> start & mask


def group_ticks(frames: Iterable[can.Message], wire: Wire, order: str = "auto",
                stats: GroupStats | None = None, after: tuple[int, int] | None = None
                ) -> Iterator[TickGroup]:
    """Yield one :class:`TickGroup` per host tick, in tick order (see the module docstring).
    ``after`` = (k, first tick): ``frames`` continue a trace after its tick k (a segment from a
    checkpoint), grouped and counted as the whole trace's would be.

    :raises ProtocolError: no valid command frame in the trace (another DBC, or not a host trace)
    :raises Undecided: bus order with receipts, and the trace cannot say what the host drained
        at a tick (the ticks before it have been yielded)
    """
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    st = stats if stats is not None else GroupStats()
    st.order = "" if order == "auto" else order
    cmd_id, host_out, main = wire.cmd_id, wire.host_out, wire.main_answers
    # per echoing feedback ID: (frame codec, raw fields, echo signal, modulus), looked up once
    echo_fields = {i: (fc, wire.raw_fields[i], sig, mod) for i, (fc, sig, mod) in wire.echo.items()}
    n_main = len(main)
    tmod, half = wire.tick_mod, wire.tick_mod // 2
    k_prev: int | None = None
    if after is not None:
        k_prev, st.first_tick = after
    group: TickGroup | None = None       # the last command's tick, still taking extra output
    p_frames: list = []                  # drained before the next command
    p_answered: set = set()              # main-answer IDs among them answering the last command
    held: dict[int, list] = {}           # drain tick -> answers found before their command
    # bus order with receipts (see the module docstring)
    receipt_id = wire.receipt_id
    by_receipt = False                   # set once the order is known
    before = 0                           # frames of p_frames recorded before the last command
    count: int | None = None             # the last receipt's Drained (None: none counted yet)
    last_digest = 0
    decided: int | None = None           # the last tick whose receipt decided its drain
    gap: list = []                       # an Undecided to raise once the groups before it are out

    def answers(m, k_last: int) -> int | None:
        """Tick of the command feedback ``m`` answers, counted from ``k_last`` (the latest
        command with its echo, or one not seen yet); None: no valid echo."""
        entry = echo_fields.get(m.arbitration_id)
        if entry is None or m.is_error_frame or m.is_remote_frame or m.is_fd or m.is_extended_id:
            return None
        fc, fields, signal, mod = entry
        echo = _read(fc, fields, signal, m.data)
        if echo is None:
            return None
        j = k_last - ((k_last - echo) % mod)               # the latest command with this echo
        return j + mod if k_last - j > mod // 2 else j     # or one not seen yet

    def drain(k: int) -> list:
        nonlocal p_frames, p_answered
        frames, answered = p_frames, p_answered
        if held and k in held:
            late_found = held.pop(k)
            frames = frames + late_found
            answered = answered | {m.arbitration_id for m in late_found
                                   if m.arbitration_id in main}
        if k_prev is not None and k == k_prev + 1 and len(answered) < n_main:
            st.unpaired += 1
        p_frames, p_answered = [], set()
        return frames

    def command(m) -> list | None:
        """A sent HOST_CMD: the groups it completes (None: not a usable command)."""
        nonlocal k_prev, group, before
        tick = wire.command_tick(m)
        if tick is None:
            st.bad_commands += 1
            if st.commands == 0 and st.bad_commands >= _GIVE_UP_BAD:
                raise ProtocolError(cmd_id, f"{st.bad_commands} {wire.cmd.name} frames with "
                                            "a bad DLC or CRC and no valid one: recorded "
                                            "with another CAN database?")
            return None
        if wire.tick_signal is None:     # no tick on the wire: the first command is tick 0
            tick = 0 if k_prev is None else (k_prev + 1) % tmod
        if k_prev is None:
            k = st.first_tick = tick
        else:
            d = (tick - k_prev + half) % tmod - half
            if d <= 0:
                st.duplicates += 1
                return None
            k = k_prev + d
        done = [group] if group is not None else []
        if by_receipt:
            if group is not None and decided != group.k:
                raise Undecided(group.k, f"no valid {wire.receipt.name} after its "
                                         f"{wire.cmd.name}: which frames the host drained is "
                                         "not in the trace (the recorder lost it)")
            if k_prev is not None and k > k_prev + 1:
                st.missing += 1
                gap.append(Undecided(k_prev + 1, f"its {wire.cmd.name} is not in the trace "
                                                 "(the recorder lost frames)"))
            group = TickGroup(k, [], [m], m.timestamp)
            before = len(p_frames)
        else:
            if k_prev is not None:
                for kk in range(k_prev + 1, k):              # commands the trace lacks
                    st.missing += 1
                    done.append(TickGroup(kk, drain(kk), [], math.nan))
            group = TickGroup(k, drain(k), [m], m.timestamp)
        st.commands += 1
        st.last_tick = k_prev = k
        return done

    def receipt(m) -> bool:
        """The receipt ``m`` after the command of ``group``: take its drain (False: a copy of
        the one already taken, not kept)."""
        nonlocal before, count, last_digest, decided
        k, name = group.k, wire.receipt.name
        r = wire.receipt_of(m)
        if r is None:
            raise Undecided(k, f"the {name} after its {wire.cmd.name} has a bad DLC or CRC")
        tick, drained, digest = r
        if decided == k:
            st.duplicates += 1
            return False
        if tick != k % wire.receipt_tick_mod:
            raise Undecided(k, f"the {name} after its {wire.cmd.name} is for tick {tick} "
                               "(the recorder lost or reordered frames)")
        if count is None and drained == 0:
            n = 0                        # nothing received yet: the frames so far wait
        elif count is None:              # the first frames counted: find them in the trace
            ends = [i for i in range(before - 1, -1, -1) if frame_digest(p_frames[i]) == digest]
            if not ends:
                raise Undecided(k, f"the host had received {drained:,} frames; the last "
                                   f"(LastDigest 0x{digest:04X}) is none of the {before:,} "
                                   "recorded before its command (the recorder lost frames)")
            first = ends[0] + 1 - drained
            if first < 0:
                raise Undecided(k, f"the host had received {drained:,} frames, the trace holds "
                                   f"only {ends[0] + 1:,} before its command (the recording "
                                   "started after the host's bus opened, or lost frames)")
            st.not_received += first     # recorded before the host's bus opened
            del p_frames[:first]
            before -= first
            n = drained
        else:
            n = (drained - count) % wire.drained_mod
            if n > before:
                raise Undecided(k, f"the host drained {n} frames at this tick, the trace holds "
                                   f"{before} it had not drained before its command (the "
                                   "recorder lost frames)")
            got = frame_digest(p_frames[n - 1]) if n else last_digest
            if got != digest:
                raise Undecided(k, f"the last frame the host drained at this tick (LastDigest "
                                   f"0x{digest:04X}) is not the {n}th recorded after the last "
                                   f"tick's (0x{got:04X}): the recorder lost, added or "
                                   "reordered frames")
        group.drained = taken = p_frames[:n]
        del p_frames[:n]
        before -= n
        if n or count is not None:
            count, last_digest = drained, digest
        decided = k
        st.receipts += 1
        answered = set()
        for f in taken:                  # pairing, as counted without receipts
            j = answers(f, k - 1)
            if j is None:
                continue
            if j < st.first_tick or j >= k:
                st.orphans += 1
            elif f.arbitration_id in main:
                if j == k - 1:
                    answered.add(f.arbitration_id)
                else:
                    st.late += 1
        if k > st.first_tick and len(answered) < n_main:
            st.unpaired += 1
        return True

    def place(m) -> list | None:
        """The groups completed by frame ``m``: None (most frames), or one or more (a gap)."""
        mid = m.arbitration_id
        if (m.is_rx is False) if recorded else (mid in host_out):      # the host's output
            if mid == cmd_id:
                return command(m)
            if group is None:    # output before any command: nothing to attach it to
                st.before_first += 1
            elif not by_receipt or mid != receipt_id or receipt(m):
                group.sent.append(m)
            return None
        if k_prev is None:
            st.before_first += 1
        if by_receipt:
            if wire.host_receives(m):
                p_frames.append(m)
            else:
                st.not_received += 1
            return None
        p_frames.append(m)
        if k_prev is None:
            return None
        j = answers(m, k_prev)
        if j is None:
            return None
        if j > k_prev:
            if not recorded:     # a bus recorder's misordered file: put it back in its drain
                p_frames.pop()
                held.setdefault(j + 1, []).append(m)
                st.held += 1
            # the host's own recording is its processing order: an answer to a command not yet
            # sent (garbage whose CRC passed, a babbler) stays where the host drained it
        elif j < st.first_tick:
            st.orphans += 1
        elif mid in main:
            if j == k_prev:
                p_answered.add(mid)
            else:
                st.late += 1
        return None

    def ordered(kind: str) -> None:
        nonlocal recorded, by_receipt
        st.order = kind
        recorded = kind == "recorded"
        by_receipt = kind == "bus" and receipt_id is not None

    recorded = False
    if st.order:
        ordered(st.order)
    it = iter(frames)
    if st.order == "":
        early: list = []                 # frames before the order is known
        for msg in it:
            if msg.arbitration_id == cmd_id and wire.command_tick(msg) is not None:
                ordered("recorded" if msg.is_rx is False else "bus")
                early.append(msg)
                break
            early.append(msg)
            if len(early) > 200_000:
                raise ProtocolError(cmd_id, "no valid command frame in the first 200,000 "
                                            "frames: not a host trace, or another DBC")
        if st.order != "":
            for m in early:
                done = place(m)
                if done:
                    yield from done
                if gap:
                    raise gap[0]
        early = []
    for msg in it:
        done = place(msg)
        if done:
            yield from done
            if gap:
                raise gap[0]

    if st.order == "" or st.commands == 0:
        raise ProtocolError(cmd_id, f"no {wire.cmd.name} with a valid DLC and CRC in the trace: "
                                    "recorded with another CAN database, or not a host trace")
    if group is not None:
        if by_receipt and decided != group.k:
            raise Undecided(group.k, f"no valid {wire.receipt.name} after its {wire.cmd.name}: "
                                     "the trace ends before it")
        yield group
    st.after_last += len(p_frames) + sum(map(len, held.values()))
