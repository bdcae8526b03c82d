"""Choosing and rewriting the frames of a trace for playback: a time window, ID and sender
filters, ID remapping. Parsed from the command-line spellings, applied to a frame stream."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Iterator

import can

from enps_drivers.dbc import Protocol
from hil.errors import ConfigError


def parse_ids(text: str, protocol: Protocol | None = None, what: str = "--only") -> frozenset[int]:
    """Comma-separated frame IDs (hex ``0x…`` or decimal) or frame names ``"HOST_CMD,DRIVE_FB"``
    (names need the DBC)."""
    ids = set()
    for part in filter(None, (p.strip() for p in text.split(","))):
        try:
            frame_id = int(part, 0)
        except ValueError:
            pass
        else:
            if not 0 <= frame_id <= 0x1FFFFFFF:
                raise ConfigError(what, None, f"{part!r} is no CAN frame ID (0 to 0x1FFFFFFF)")
            ids.add(frame_id)
            continue
        spec = next((f for f in protocol.frames if f.name == part), None) if protocol else None
        if spec is None:
            raise ConfigError(what, None, f"{part!r} is neither a frame ID nor a frame of the DBC")
        ids.add(spec.frame_id)
    if not ids:
        raise ConfigError(what, None, "no IDs given")
    return frozenset(ids)


def parse_window(text: str) -> tuple[float, float]:
    """``"START:END"`` in seconds from the trace's first frame; either side may be empty."""
    start, sep, end = text.partition(":")
    if not sep:
        raise ConfigError("--window", None, f"expected START:END in seconds, got {text!r}")
    try:
        lo = float(start) if start.strip() else 0.0
        hi = float(end) if end.strip() else math.inf
    except ValueError:
        raise ConfigError("--window", None, f"expected START:END in seconds, got {text!r}") from None
    if not (lo >= 0 and hi > lo):
        raise ConfigError("--window", None, f"need 0 <= START < END, got {text!r}")
    return lo, hi


def parse_remap(items: Iterable[str]) -> dict[int, int]:
    """``["OLD=NEW", ...]``, each a frame ID (hex ``0x…`` or decimal) → {OLD: NEW}."""
    out = {}
    for item in items:
        old, sep, new = item.partition("=")
        try:
            a, b = int(old, 0), int(new, 0)
        except ValueError:
            raise ConfigError("--remap", None, f"expected OLD=NEW frame IDs, got {item!r}") from None
        if not sep or not (0 <= a <= 0x1FFFFFFF and 0 <= b <= 0x1FFFFFFF):
            raise ConfigError("--remap", None, f"expected OLD=NEW frame IDs, got {item!r}")
        out[a] = b
    return out


def sender_ids(protocol: Protocol, node: str) -> frozenset[int]:
    if node not in protocol.nodes:
        raise ConfigError("--sender", None, f"no node {node!r} in {protocol.path.name} "
                                            f"(nodes: {', '.join(protocol.nodes)})")
    return frozenset(f.frame_id for f in protocol.sent_by(node))


@dataclass
class Selection:
    window: tuple[float, float] = (0.0, math.inf)
    only: frozenset[int] | None = None
    exclude: frozenset[int] = frozenset()
    remap: dict[int, int] = field(default_factory=dict)
    skip_odd: bool = False          # leave out error frames (a bus cannot send them)
    selected: int = 0
    skipped: int = 0

    def apply(self, frames: Iterable[can.Message]) -> Iterator[tuple[float, can.Message]]:
        """Yield ``(timestamp, frame)`` of the selected frames, remapped; the window is
        measured from the trace's first frame, whatever is selected."""
        lo, hi = self.window
        only, exclude, remap = self.only, self.exclude, self.remap
        t_first = None
        past = 0                    # frames after the window in a row (one late stamp is noise)
        for msg in frames:
            ts = msg.timestamp
            if t_first is None:
                t_first = ts
            rel = ts - t_first
            if rel < lo:
                self.skipped += 1
                continue
            if rel >= hi:
                past += 1
                if past > 1000:
                    break
                continue
            past = 0
            fid = msg.arbitration_id
            if (only is not None and fid not in only) or fid in exclude or \
                    (self.skip_odd and msg.is_error_frame):
                self.skipped += 1
                continue
            if fid in remap:
                msg.arbitration_id = remap[fid]
                if remap[fid] > 0x7FF:
                    msg.is_extended_id = True
            self.selected += 1
            yield ts, msg
