"""Reception rules: classify every frame, count each class, use only good frames.

Order of the checks (the first that fails names the class):

1. error frame, FD frame, remote frame, 29-bit ID        → counted and dropped
2. ID not in the DBC                                       → ``UNKNOWN_ID``
3. ID in the DBC but not consumed by this node             → ``NOT_CONSUMED``
4. DLC other than the DBC's                                → ``WRONG_DLC``
5. E2E CRC wrong (protected frames)                        → ``BAD_CRC``
6. a raw value outside what the DBC min/max encode to      → ``OUT_OF_RANGE``
7. answers (frames with a tick echo, once this node has sent a command): the echo names no
   command sent in the last ``window + 1`` ticks, or, for a frame sent every P-th tick, a
   command whose tick is not a multiple of P                      → ``IMPLAUSIBLE_ECHO``
8. values the bench cannot report (:mod:`enps_drivers.plausibility`, where the node has rules)
                                                           → ``IMPLAUSIBLE_VALUE``
9. cyclic protected frames: counter equal to the last one  → ``REPEATED_COUNTER``;
   counter further than the next one                       → ``SKIPPED_COUNTER`` (``lost`` = gap)
10. answers: the command named is not newer than the one the last good frame answered
                                                           → ``IMPLAUSIBLE_ECHO``
11. otherwise                                              → ``GOOD``

Only a ``GOOD`` frame's values are used; for every other class the last good values keep their
age. A frame whose CRC is good updates the counter reference even when it is dropped (its counter
can be trusted), so one lost frame costs one dropped frame and the stream resynchronises on the
next. Event frames (ESTOP, BENCH_CTRL: ``CycleTicks`` 0) are not sequence-checked: they are
idempotent and a stop must act whatever its counter.

Plausibility of answers (rules 7 and 10). A controller answers each command once, in order, with
the low bits of the command's tick. A frame echoing a tick this node did not send in the last
``window + 1`` ticks (the link timeout: an older answer would make the link lost anyway) is not
an answer to it — random payloads (a babbling node) pass the CRC 1 time in 256 and the counter
1 in 15, and this check takes a further (window + 1) / 2^bits of them (and of a frame sent
every P-th tick, with the answers to the commands whose tick is a multiple of P, 1/P of those);
a frame answering a command no newer than the last good answer takes all but those still
unanswered. Rules 7 and 8 come before the counter check and leave the counter reference alone
(the frame is not believed to come from the controller; a CRC passed by chance must not
desynchronise the real stream); rule 10 comes after it, so a duplicated or reordered frame
keeps its counter class. What was sent is :class:`CommandWindow`, kept by the sender
(``enps_drivers.host.HostDrivers``): the rule depends only on the node's own commands, never on a
clock, so a replay of a recording classifies alike.

Every frame at both ends of the link passes :meth:`Receiver.classify` every tick, so it is kept
light: rules 4 to 6 are one function per frame generated from the DBC
(:meth:`enps_drivers.codec.FrameCodec.verifier`), the rest is written once, below.
"""

from __future__ import annotations

import enum
from collections import Counter
from typing import Iterable, NamedTuple

from enps_drivers.codec import Codec, Values
from enps_drivers.dbc import COUNTER_SIGNAL
from enps_drivers.plausibility import Compiled, plausible


class Verdict(enum.Enum):
    GOOD = "good"
    WRONG_DLC = "wrong DLC"
    BAD_CRC = "bad CRC"
    REPEATED_COUNTER = "repeated counter"
    SKIPPED_COUNTER = "skipped counter"
    OUT_OF_RANGE = "out-of-range value"
    UNKNOWN_ID = "unknown ID"
    NOT_CONSUMED = "not consumed by this node"
    ERROR_FRAME = "error frame"
    REMOTE_FRAME = "remote frame"
    FD_FRAME = "FD frame"
    EXTENDED_ID = "extended ID"
    IMPLAUSIBLE_ECHO = "echo of no recent command"
    IMPLAUSIBLE_VALUE = "value the bench cannot report"

    # members are singletons, so identity is their hash; Enum's own hashes the name in Python,
    # a cost every counted frame paid twice
    __hash__ = object.__hash__


class Reception(NamedTuple):
    verdict: Verdict
    frame: str | None       # DBC frame name, None when the ID is not in the DBC
    values: Values | None   # decoded DBC values, only for GOOD
    lost: int               # frames lost before this one (SKIPPED_COUNTER), else 0


_GOOD, _OUT_OF_RANGE = Verdict.GOOD, Verdict.OUT_OF_RANGE


class CommandWindow:
    """The commands a node sent, as the answers to them echo them: for each echo value, the
    tick of the last command that carried it. ``window`` is the link timeout in ticks.

    An answer drained at tick k to the command of tick j is plausible when 0 <= k - j <=
    window + 1 (j <= k - 1 when a tick drains before it sends; the answer's data age is then
    k - 1 - j <= window). Echo values are looked up modulo their width, so the 8-bit echo and
    the 16-bit command tick wrap as they like; ticks stay whole integers. With window + 1 of
    2^bits or more the echo cannot tell the commands apart: every echo of the last 2^bits
    commands is plausible.
    """

    __slots__ = ("modulus", "span", "armed", "_at")

    def __init__(self, echo_modulus: int, window: int):
        if echo_modulus < 2 or window < 0:
            raise ValueError("echo_modulus must be at least 2 and window not negative")
        self.modulus = echo_modulus
        self.span = window + 1
        self.armed = False                       # nothing sent yet: nothing to check against
        self._at: list[int | None] = [None] * echo_modulus

    def sent(self, tick: int, echo: int) -> None:
        """The command of ``tick`` went out; its answers will echo ``echo``."""
        self._at[echo % self.modulus] = tick
        self.armed = True

    def answered(self, echo, tick: int) -> int | None:
        """Tick of the command an answer drained at ``tick`` with ``echo`` answers, or None if
        no command sent in the window carried that echo."""
        if type(echo) is not int:
            if echo != echo or not float(echo).is_integer():   # NaN or a fraction: no echo
                return None
            echo = int(echo)
        if not 0 <= echo < self.modulus:
            return None
        j = self._at[echo]
        if j is None or not 0 <= tick - j <= self.span:
            return None
        return j


class _Stream:
    """Per-frame reception state."""

    __slots__ = ("codec", "name", "verify", "modulus", "sequenced", "counts", "last_counter",
                 "last_values", "last_tick", "echo_signal", "window", "every", "last_answered",
                 "rules")

    def __init__(self, codec, counts: Counter):
        spec = codec.spec
        self.codec = codec
        self.name = codec.name
        # rules 4 to 6 in one call: the values, or the verdict of the first check that fails
        self.verify = codec.verifier(Verdict.WRONG_DLC, Verdict.BAD_CRC, Verdict.OUT_OF_RANGE)
        self.modulus = spec.counter_modulus if spec.protected else 0
        self.sequenced = spec.protected and spec.cyclic
        self.counts = counts                    # this frame's entry of Receiver.frame_counts
        self.last_counter: int | None = None
        self.last_values: Values | None = None
        self.last_tick: int | None = None
        # answers: the echo signal, the sender's CommandWindow, the command the last good
        # frame answered (see Receiver.check_answers)
        self.echo_signal: str | None = None
        self.window: CommandWindow | None = None
        self.every: tuple[int, int] | None = None   # (tick modulus, P) of a slow frame
        self.last_answered: int | None = None
        self.rules: Compiled | None = None     # rule 8 (Receiver.check_values)

    def answered(self, window: CommandWindow, echo, tick: int) -> int | None:
        """Tick of the command this stream's frame with ``echo`` answers (rule 7), or None."""
        j = window.answered(echo, tick)
        every = self.every
        if j is not None and every is not None and (j % every[0]) % every[1]:
            return None
        return j


class Receiver:
    """Classifies the frames one node consumes; keeps counts and the last good value of each."""

    def __init__(self, codec: Codec, consumes: Iterable[str]):
        self.codec = codec
        self.counts: Counter[Verdict] = Counter()
        self.frame_counts: dict[str, Counter[Verdict]] = {}
        self._streams = {}
        for name in consumes:
            fc = codec[name]
            counts = self.frame_counts.setdefault(fc.name, Counter())
            self._streams[fc.frame_id] = _Stream(fc, counts)
        self._known = set(codec.by_id)
        self.lost: Counter[str] = Counter()
        # per consumed frame, the last one dropped: (verdict, tick), to say why a stream went
        # quiet (HostTick names it when a controller is lost)
        self.last_rejected: dict[str, tuple[Verdict, int]] = {}

    def check_answers(self, name: str, echo_signal: str, window: CommandWindow,
                      tick_modulus: int | None = None) -> None:
        """Frames ``name`` answer this node's commands and echo them in ``echo_signal``: check
        them against ``window`` (rules 7 and 10 of the module docstring). A frame sent every
        P-th tick (DBC ``CycleTicks`` P > 1) answers only the commands whose tick, as sent
        (modulo ``tick_modulus``), is a multiple of P."""
        stream = self._streams[self.codec[name].frame_id]
        stream.codec.spec.signal(echo_signal)  # KeyError for a signal the frame does not have
        stream.echo_signal, stream.window = echo_signal, window
        period = stream.codec.spec.cycle_ticks
        if period > 1 and tick_modulus is not None:
            stream.every = (tick_modulus, period)

    def check_values(self, name: str, rules: Compiled) -> None:
        """Frames ``name`` must keep ``rules`` (rule 8; :mod:`enps_drivers.plausibility`)."""
        self._streams[self.codec[name].frame_id].rules = rules

    def classify(self, msg, tick: int) -> Reception:
        """Classify ``msg`` (a ``can.Message`` or ``(arbitration_id, data)``) received at ``tick``."""
        if type(msg) is tuple:
            frame_id, data = msg
            dlc = len(data)
        else:
            if msg.is_error_frame or msg.is_fd or msg.is_remote_frame or msg.is_extended_id:
                return self._drop(_kind_verdict(msg), None)
            frame_id, data, dlc = msg.arbitration_id, msg.data, msg.dlc
        stream = self._streams.get(frame_id)
        if stream is None:
            if frame_id in self._known:
                return self._drop(Verdict.NOT_CONSUMED, self.codec.by_id[frame_id].name)
            return self._drop(Verdict.UNKNOWN_ID, None)
        name = stream.name
        data = bytes(data)
        values = stream.verify(data, dlc)
        window = stream.window
        if window is not None and not window.armed:
            window = None                       # nothing sent yet: no answer to check
        if type(values) is not dict:            # WRONG_DLC, BAD_CRC or OUT_OF_RANGE
            if values is _OUT_OF_RANGE and stream.sequenced:
                # the CRC is good, so the counter is trustworthy if valid
                raw = stream.codec.decode(data)
                counter = raw[COUNTER_SIGNAL]
                if counter < stream.modulus and (
                        window is None
                        or stream.answered(window, raw[stream.echo_signal], tick) is not None):
                    stream.last_counter = counter
            return self._count(values, name, tick)
        lost = 0
        verdict = _GOOD
        answered = None
        if window is not None:
            answered = stream.answered(window, values[stream.echo_signal], tick)
            if answered is None:
                return self._count(Verdict.IMPLAUSIBLE_ECHO, name, tick)
        rules = stream.rules
        if rules is not None:
            if answered is not None and stream.last_answered is not None:
                n = answered - stream.last_answered
            else:
                n = None if stream.last_tick is None else tick - stream.last_tick
            if not plausible(rules, values, stream.last_values, n):
                return self._count(Verdict.IMPLAUSIBLE_VALUE, name, tick)
        if stream.sequenced:
            counter = values[COUNTER_SIGNAL]
            previous = stream.last_counter
            stream.last_counter = counter
            if previous is not None:
                delta = (counter - previous) % stream.modulus  # e2e.counter_delta, inlined
                if delta == 0:
                    verdict = Verdict.REPEATED_COUNTER
                elif delta > 1:
                    verdict = Verdict.SKIPPED_COUNTER
                    lost = delta - 1
                    self.lost[name] += lost
        if verdict is not _GOOD:
            return self._count(verdict, name, tick, lost)
        if answered is not None:
            previous = stream.last_answered
            if previous is not None and answered <= previous:
                return self._count(Verdict.IMPLAUSIBLE_ECHO, name, tick)
            stream.last_answered = answered
        stream.last_values = values
        stream.last_tick = tick
        self.counts[_GOOD] += 1
        stream.counts[_GOOD] += 1
        return Reception(_GOOD, name, values, 0)

    def _drop(self, verdict: Verdict, name: str | None) -> Reception:
        self.counts[verdict] += 1
        return Reception(verdict, name, None, 0)

    def _count(self, verdict: Verdict, name: str, tick: int, lost: int = 0) -> Reception:
        self.counts[verdict] += 1
        self.frame_counts[name][verdict] += 1
        self.last_rejected[name] = (verdict, tick)
        return Reception(verdict, name, None, lost)

    # -- the last good value of each frame ---------------------------------------------------
    def last(self, name: str) -> tuple[Values | None, int | None]:
        """(values, tick) of the last good ``name`` frame; (None, None) if none yet."""
        stream = self._streams[self.codec[name].frame_id]
        return stream.last_values, stream.last_tick

    def age(self, name: str, tick: int) -> int | None:
        """Ticks since the last good ``name`` frame (None if never seen)."""
        last_tick = self._streams[self.codec[name].frame_id].last_tick
        return None if last_tick is None else tick - last_tick


def _kind_verdict(msg) -> Verdict:
    """The class of a frame that is not a classic data frame with an 11-bit ID (check order 1)."""
    if msg.is_error_frame:
        return Verdict.ERROR_FRAME
    if msg.is_fd:
        return Verdict.FD_FRAME
    if msg.is_remote_frame:
        return Verdict.REMOTE_FRAME
    return Verdict.EXTENDED_ID
