"""Live decoded view of the bench traffic: what ``hil monitor`` shows.

Every frame is classified with the same reception rules as the host and the emulator (so the
view's bad-frame counts are the ones a node would see) and the last good values of each frame
are kept in the DBC's own units (rpm, N·m, A: the edge), value-table codes by their names.
Pure apart from the clock the caller passes in; the command draws it with rich.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from enps_drivers.busload import frame_bits
from enps_drivers.codec import Codec
from enps_drivers.dbc import COUNTER_SIGNAL, CRC_SIGNAL, Protocol, load_protocol
from enps_drivers.receiver import Receiver, Verdict

RATE_WINDOW_S = 1.0
CAN_EFF_FLAG = 0x80000000       # python-can's filters: the extended-ID bit, as SocketCAN's
CAN_INV_FILTER = 0x20000000     # SocketCAN: a filter that matches what does not match


@dataclass(frozen=True)
class IdFilter:
    """candump's and python-can's ``ID:MASK`` (match) or ``ID~MASK`` (no match), hex."""
    can_id: int
    mask: int
    invert: bool = False

    def matches(self, frame_id: int) -> bool:
        return ((frame_id & self.mask) == (self.can_id & self.mask)) != self.invert


def parse_filter(text: str, protocol=None) -> IdFilter:
    """``"100:7FC"``, ``"100~7FF"`` (hex, as candump and python-can take them), ``"123"`` (that
    ID) or a DBC frame name; ValueError naming the word otherwise."""
    protocol = protocol or load_protocol()
    if text in {f.name for f in protocol.frames}:
        return IdFilter(protocol.frame(text).frame_id, 0x1FFFFFFF)
    sep = ":" if ":" in text else "~" if "~" in text else None
    can_id, mask = text.split(sep, 1) if sep else (text, "1FFFFFFF")
    try:
        return IdFilter(int(can_id, 16), int(mask, 16), sep == "~")
    except ValueError:
        raise ValueError(f"{text!r}: expected ID:MASK or ID~MASK in hex, an ID in hex or a "
                         f"frame name of the DBC") from None


class TrafficView:
    def __init__(self, bitrate: int | None = None, filters: list[IdFilter] = (),
                 protocol: Protocol | None = None):
        protocol = protocol if protocol is not None else load_protocol()
        self.codec = Codec(protocol)
        self.receiver = Receiver(self.codec, [f.name for f in protocol.frames])
        self.bitrate = bitrate or protocol.baudrate
        self.filters = tuple(filters)
        self.specs = {f.name: f for f in protocol.frames if self.shown(f.frame_id)}
        self.names = list(self.specs)
        self._arrivals: dict[str, deque] = {n: deque() for n in self.names + ["other"]}
        self._last_seen: dict[str, float] = {}
        self._raw: dict[str, bytes] = {}
        self._bits: deque = deque()
        self.frames = 0
        self.paused_rows: list | None = None

    def shown(self, frame_id: int) -> bool:
        """The ID passes the filters: any one that matches (none given: every ID)."""
        return not self.filters or any(f.matches(frame_id) for f in self.filters)

    def add(self, msg, now: float) -> Verdict | None:
        """One frame received at ``now`` (s, any monotonic clock). Frames the filters leave out
        count in the bus load only (None returned)."""
        dlc = getattr(msg, "dlc", 8)
        self._bits.append((now, frame_bits(min(dlc, 8), bool(getattr(msg, "is_extended_id", False)))))
        if not self.shown(msg.arbitration_id):
            return None
        self.frames += 1
        r = self.receiver.classify(msg, self.frames)
        name = r.frame if r.frame in self._arrivals else "other"
        self._arrivals[name].append(now)
        self._last_seen[name] = now
        self._raw[name] = bytes(msg.data)
        return r.verdict

    def rates(self, now: float) -> dict[str, float]:
        out = {}
        for name, q in self._arrivals.items():
            while q and q[0] < now - RATE_WINDOW_S:
                q.popleft()
            out[name] = len(q) / RATE_WINDOW_S
        return out

    def age(self, name: str, now: float) -> float | None:
        """Seconds since the last frame of ``name`` (good or not); None if none came."""
        seen = self._last_seen.get(name)
        return None if seen is None else now - seen

    def bus_load(self, now: float) -> float:
        """Worst-case share of the bus the last second's frames took (bit stuffing included)."""
        q = self._bits
        while q and q[0][0] < now - RATE_WINDOW_S:
            q.popleft()
        if not self.bitrate:     # neither the bus spec nor the DBC says: not known
            return float("nan")
        return sum(b for _, b in q) / RATE_WINDOW_S / self.bitrate

    def latest(self, name: str) -> dict[str, float]:
        values, _ = self.receiver.last(name)
        if not values:
            return {}
        return {k: v for k, v in values.items() if k not in (COUNTER_SIGNAL, CRC_SIGNAL)}

    def shown_values(self, name: str) -> list[str]:
        """``Signal=value unit`` of the last good frame, a value-table code by its name."""
        out = []
        for signal, value in self.latest(name).items():
            spec = self.specs[name].signal(signal)
            text = spec.choices.get(int(value)) if spec.choices and float(value).is_integer() \
                else None
            out.append(f"{signal}={text}" if text is not None else
                       f"{signal}={_fmt(value)}" + (f" {spec.unit}" if spec.unit else ""))
        return out

    def rejected(self) -> dict[str, int]:
        return {v.name: n for v, n in self.receiver.counts.items() if n and v is not Verdict.GOOD}

    def pause(self, now: float, raw: bool = False) -> None:
        """Freeze the rows as they are (frames are still counted, and recorded)."""
        self.paused_rows = self.rows(now, raw)

    def resume(self) -> None:
        self.paused_rows = None

    def rows(self, now: float, raw: bool = False) -> list[tuple[str, ...]]:
        """(frame, ID, rate Hz, age, bad frames, latest values[, last payload]) for each frame of
        the DBC the filters show, then the other IDs; the frozen rows while paused."""
        if self.paused_rows is not None:
            return self.paused_rows
        rates = self.rates(now)
        rows = []
        for name in self.names + ["other"]:
            if name == "other":
                row = ("(other IDs)", "", f"{rates[name]:.0f}", _age(self.age(name, now)), "", "")
            else:
                fc = self.receiver.frame_counts[name]
                bad = sum(n for v, n in fc.items() if v is not Verdict.GOOD)
                row = (name, f"0x{self.specs[name].frame_id:03X}", f"{rates[name]:.0f}",
                       _age(self.age(name, now)), str(bad), "  ".join(self.shown_values(name)))
            rows.append(row + ((self._raw[name].hex(" ") if name in self._raw else "",) if raw else ()))
        return rows


def _age(seconds: float | None) -> str:
    if seconds is None:
        return "never"
    return f"{seconds * 1e3:.0f} ms" if seconds < 10 else f"{seconds:.0f} s"


def _fmt(v: float) -> str:
    return f"{v:g}" if isinstance(v, int) or float(v).is_integer() else f"{v:.3f}"
