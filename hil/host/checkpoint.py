"""Checkpoints: the host's whole state every N seconds of a run, written beside its trace so
that ``replay check`` can start anywhere (``--from``) or check a long trace in segments at once
(hil.replay.segments).

A run folder's ``checkpoints.jsonl`` holds one JSON line per checkpoint, in tick order: the
schema version, the code version, the tick the state is *before* (the host has stepped ticks
0..k−1), where tick k's frames begin in the trace (frames written before them, and the byte
offset: in a BLF the start of a container of its own, so a reader seeks there) and the state
tree of :mod:`hil.host.state`. No pickle: a line is plain data a reader can check, and floats
are kept bit for bit. A line cut by a kill is the file's last and is left out when read.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from hil import __version__
from hil.host.state import StateError, save

SCHEMA = 1
CHECKPOINTS = "checkpoints.jsonl"


def code_version() -> dict:
    return {"hil": __version__, "python": sys.version.split()[0]}


@dataclass(frozen=True)
class Checkpoint:
    tick: int                 # the state before this tick
    t_s: float                # tick · dt
    frames: int               # trace frames before this tick's
    offset: int               # byte offset of the first of them
    code: dict
    state: dict


class CheckpointWriter:
    """Writes a checkpoint every ``every`` ticks (0: none) of a run recorded by ``recorder``
    (a :class:`hil.record.FrameRecorder`); :meth:`record` is the manifest's ``checkpoints``."""

    def __init__(self, out: Path, every: int, recorder):
        self.every, self.recorder = every, recorder
        self.path = Path(out) / CHECKPOINTS
        self.ticks: list[int] = []
        self._file = None            # opened at the first checkpoint: a shorter run has none

    def due(self, k: int) -> bool:
        return self.every > 0 and k > 0 and k % self.every == 0

    def write(self, k: int, host) -> None:
        """The checkpoint before tick ``k`` of ``host``: call it before tick k's frames are
        written to the trace."""
        frames, offset = self.recorder.boundary()
        line = {"schema": SCHEMA, "code": code_version(), "tick": k, "t_s": k * host.s.dt,
                "trace": {"file": self.recorder.path.name, "frames": frames, "offset": offset},
                "state": save(host)}
        if self._file is None:
            self._file = open(self.path, "w", encoding="utf-8")
        self._file.write(json.dumps(line, separators=(",", ":")) + "\n")
        self._file.flush()
        self.ticks.append(k)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()

    def record(self) -> dict | None:
        """The manifest's ``checkpoints`` (None: none written)."""
        if not self.ticks:
            return None
        return {"file": CHECKPOINTS, "every_ticks": self.every, "count": len(self.ticks)}


def read_checkpoints(path: Path) -> list[Checkpoint]:
    """The checkpoints of a ``checkpoints.jsonl`` (none if the file is absent).

    :raises StateError: a line (other than a cut last one) that is not a checkpoint of this schema
    """
    path = Path(path)
    if not path.is_file():
        return []
    out = []
    lines = path.read_text(encoding="utf-8").split("\n")
    for n, text in enumerate(lines, 1):
        if not text:
            continue
        try:
            d = json.loads(text)
        except json.JSONDecodeError:
            if n == len(lines):          # no newline after it: cut by a kill
                break
            raise StateError(f"{path}: line {n}: not JSON") from None
        if not isinstance(d, dict) or d.get("schema") != SCHEMA:
            raise StateError(f"{path}: line {n}: not a checkpoint of schema {SCHEMA} "
                             f"(schema {d.get('schema') if isinstance(d, dict) else None!r})")
        try:
            cp = Checkpoint(int(d["tick"]), float(d["t_s"]), int(d["trace"]["frames"]),
                            int(d["trace"]["offset"]), dict(d["code"]), d["state"])
        except (KeyError, TypeError, ValueError) as exc:
            raise StateError(f"{path}: line {n}: missing or bad {exc}") from None
        if out and cp.tick <= out[-1].tick:
            raise StateError(f"{path}: line {n}: tick {cp.tick} after tick {out[-1].tick}")
        out.append(cp)
    return out
