"""Live decoded view of the bench traffic: what ``hil monitor`` shows.

Every frame is classified with the same reception rules as the host and the emulator (so the
view's bad-frame counts are the ones a node would see) and the last good values of each frame
are kept in the DBC's own units (rpm, N·m, A: the edge). Pure apart from the clock the caller
passes in; the command draws it with rich.
"""

from __future__ import annotations

from collections import deque

from drivers.busload import frame_bits
from drivers.codec import Codec
from drivers.dbc import COUNTER_SIGNAL, CRC_SIGNAL, Protocol, load_protocol
from drivers.receiver import Receiver, Verdict

RATE_WINDOW_S = 1.0


class TrafficView:
    def __init__(self, bitrate: int | None = None, protocol: Protocol | None = None):
        protocol = protocol if protocol is not None else load_protocol()
        self.codec = Codec(protocol)
        self.receiver = Receiver(self.codec, [f.name for f in protocol.frames])
        self.bitrate = bitrate or protocol.baudrate
        self.names = [f.name for f in protocol.frames]
        self._arrivals: dict[str, deque] = {n: deque() for n in self.names + ["other"]}
        self._bits: deque = deque()
        self.frames = 0

    def add(self, msg, now: float) -> Verdict:
        """One frame received at ``now`` (s, any monotonic clock)."""
        self.frames += 1
        r = self.receiver.classify(msg, self.frames)
        name = r.frame if r.frame in self._arrivals else "other"
        self._arrivals[name].append(now)
        dlc = getattr(msg, "dlc", 8)
        self._bits.append((now, frame_bits(min(dlc, 8), bool(getattr(msg, "is_extended_id", False)))))
        return r.verdict

    def rates(self, now: float) -> dict[str, float]:
        out = {}
        for name, q in self._arrivals.items():
            while q and q[0] < now - RATE_WINDOW_S:
                q.popleft()
            out[name] = len(q) / RATE_WINDOW_S
        return out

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

    def rejected(self) -> dict[str, int]:
        return {v.name: n for v, n in self.receiver.counts.items() if n and v is not Verdict.GOOD}

    def rows(self, now: float) -> list[tuple[str, str, str, str]]:
        """(frame, rate Hz, bad frames, latest values) for each frame of the DBC, plus others."""
        rates = self.rates(now)
        rows = []
        for name in self.names:
            fc = self.receiver.frame_counts[name]
            bad = sum(n for v, n in fc.items() if v is not Verdict.GOOD)
            values = "  ".join(f"{k}={_fmt(v)}" for k, v in self.latest(name).items())
            rows.append((name, f"{rates[name]:.0f}", str(bad), values))
        rows.append(("(other IDs)", f"{rates['other']:.0f}", "", ""))
        return rows


def _fmt(v: float) -> str:
    return f"{v:g}" if isinstance(v, int) or float(v).is_integer() else f"{v:.3f}"
