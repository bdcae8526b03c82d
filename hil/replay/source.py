"""Reading a trace: frames one at a time from any python-can log format, never all at once.

:func:`open_trace` checks the file before anything is replayed (it exists, its suffix is a format
python-can reads — ``.gz`` of one included — and its first frame can be read) and raises a
one-line :class:`~hil.errors.TraceError` otherwise. Iterating a :class:`Trace` then yields
``can.Message`` objects in file order and counts what a replay should know about the file
itself: frames whose timestamp goes back in time, error/remote/FD/extended frames, and a tail
that cannot be parsed (a truncated last line or container ends the iteration; it is counted and
reported, not raised).
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import can
from can.io.player import MESSAGE_READERS

from hil.errors import TraceError
from hil.replay.blf import LeanBLFReader

# what each kind of odd frame is called in reports
ERROR, REMOTE, FD, EXTENDED = "error frames", "remote frames", "FD frames", "extended-ID frames"
OUT_OF_ORDER = "timestamps back in time"
UNREADABLE = "unreadable tail"


def trace_format(path: Path) -> str:
    """The reader suffix of ``path`` (``.blf``, ``.log``...; ``.asc.gz`` → ``.asc``)."""
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes and suffixes[-1] == ".gz":
        suffixes = suffixes[:-1]
    suffix = suffixes[-1] if suffixes else ""
    if suffix not in MESSAGE_READERS:
        known = ", ".join(sorted(MESSAGE_READERS))
        raise TraceError(f"{path}: unknown trace format {suffix or path.name!r} "
                         f"(python-can reads {known}, optionally .gz)")
    return suffix


@dataclass
class TraceCounts:
    """What the file itself held besides plain frames (see the module docstring)."""

    frames: int = 0
    odd: Counter = field(default_factory=Counter)
    unreadable: str = ""          # why reading stopped early ("" when the file was read to its end)

    def lines(self) -> list[str]:
        out = [f"{n:,} {what}" for what, n in sorted(self.odd.items()) if n]
        if self.unreadable:
            out.append(f"{UNREADABLE} after frame {self.frames:,}: {self.unreadable}")
        return out


class Trace:
    """A trace file opened for streaming; iterate it once (open another for a second pass)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.format = trace_format(self.path)
        if not self.path.is_file():
            raise TraceError(f"{self.path}: no such trace file")
        self.size = self.path.stat().st_size
        self.counts = TraceCounts()
        self._reader = self._open()
        self._it = iter(self._reader)
        self._first = self._read_first()

    def _open(self):
        try:
            if self.path.suffix.lower() == ".blf":   # the format hil run writes: the lean reader
                return LeanBLFReader(str(self.path))
            return can.LogReader(str(self.path))
        except Exception as exc:  # each reader raises its own kinds on a bad header
            raise TraceError(f"{self.path}: not a {self.format} trace: {_first_line(exc)}") from None

    def _read_first(self) -> can.Message | None:
        try:
            return next(self._it)
        except StopIteration:
            self.close()
            raise TraceError(f"{self.path}: no CAN frames in this file (not a trace?)") from None
        except Exception as exc:
            self.close()
            raise TraceError(f"{self.path}: not a {self.format} trace: {_first_line(exc)}") from None

    def position(self) -> int:
        """Bytes of the file read so far (for progress; the reader's buffer ahead included)."""
        try:
            f = self._reader.file
            return os.lseek(f.fileno(), 0, os.SEEK_CUR)
        except (AttributeError, OSError, ValueError):
            return 0

    def __iter__(self) -> Iterator[can.Message]:
        counts, odd = self.counts, self.counts.odd
        last_ts = -float("inf")
        msg, it = self._first, self._it
        self._first = None
        if msg is None:
            raise RuntimeError("a Trace can be iterated only once")
        try:
            while True:
                counts.frames += 1
                ts = msg.timestamp
                if ts < last_ts:
                    odd[OUT_OF_ORDER] += 1
                else:
                    last_ts = ts
                if msg.is_error_frame:
                    odd[ERROR] += 1
                elif msg.is_remote_frame:
                    odd[REMOTE] += 1
                elif msg.is_fd:
                    odd[FD] += 1
                elif msg.is_extended_id:
                    odd[EXTENDED] += 1
                yield msg
                try:
                    msg = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # truncated last line/container, garbage at the end
                    counts.unreadable = _first_line(exc)
                    return
        finally:
            self.close()

    def close(self) -> None:
        try:
            self._reader.stop()
        except Exception:  # closing a half-read file must not hide the real report
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_trace(path: str | Path) -> Trace:
    """Open ``path`` for streaming. :raises TraceError: missing, unknown format, not a trace."""
    return Trace(Path(path))


def with_progress(trace: Trace, update: Callable[[int, int], None], every: int = 4096
                  ) -> Iterator[can.Message]:
    """Iterate ``trace`` calling ``update(frames, bytes_read)`` every ``every`` frames."""
    n = 0
    for msg in trace:
        yield msg
        n += 1
        if n % every == 0:
            update(n, trace.position())
    update(n, trace.size)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
