"""Reading a trace: frames one at a time from any python-can log format, never all at once.

:func:`open_trace` checks the file before anything is replayed (it exists, its suffix is a format
python-can reads — ``.gz`` of one included — and its first frame can be read) and raises a
one-line :class:`~hil.errors.TraceError` otherwise. Iterating a :class:`Trace` then yields
``can.Message`` objects in file order and counts what a replay should know about the file
itself: frames whose timestamp goes back in time, error/remote/FD/extended frames.

It also says whether the frames read are the whole trace, as far as the file can tell
(``counts.incomplete``, empty when nothing says otherwise): a BLF shorter than its header says
(bytes, then objects), an ASC without its closing ``End TriggerBlock``, a tail that cannot be
parsed (a truncated line, gzip stream or container), a timestamp that is not a finite number or
goes back by more than :data:`BACK_TOLERANCE_S`. Reading stops at the first bad frame; what came
before it is still yielded, so a caller can check that part and say how much it was.
"""

from __future__ import annotations

import math
import os
import sys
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
# The host's own recording stamps a drained frame when it arrived and a command when it was sent,
# so a frame drained after a command can be older than it by that tick's work and any stall.
# A second back is no stall: the frames that follow are of another recording.
BACK_TOLERANCE_S = 1.0
_ASC_END = b"end triggerblock"       # the last line of an ASC file (python-can's and Vector's)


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
    expected: int | None = None   # frames the file's own header counts (None: it does not say)
    incomplete: str = ""          # why the frames read are not the whole trace ("" if nothing says)

    def odd_lines(self) -> list[str]:
        return [f"{n:,} {what}" for what, n in sorted(self.odd.items()) if n]

    def lines(self) -> list[str]:
        return self.odd_lines() + ([f"incomplete: {self.incomplete}"] if self.incomplete else [])


class Trace:
    """A trace file opened for streaming; iterate it once (open another for a second pass)."""

    def __init__(self, path: Path, start: tuple[int, int] | None = None, stop: int | None = None):
        self.path = Path(path)
        self.stop = stop
        self.format = trace_format(self.path)
        if not self.path.is_file():
            raise TraceError(f"{self.path}: no such trace file")
        self.size = self.path.stat().st_size
        self.counts = TraceCounts()
        self._reader = self._open()
        self.counts.expected, self.counts.incomplete = self._header_claims()
        if start is not None:
            self._seek(*start)
        self._it = iter(self._reader)
        self._first = self._read_first()

    def _open(self):
        try:
            if self.path.suffix.lower() == ".blf":   # the format hil run writes: the lean reader
                return LeanBLFReader(str(self.path))
            return can.LogReader(str(self.path))
        except Exception as exc:  # each reader raises its own kinds on a bad header
            raise TraceError(f"{self.path}: not a {self.format} trace: {_first_line(exc)}") from None

    def _header_claims(self) -> tuple[int | None, str]:
        """(frames the header counts, why the file is shorter than it says) before reading."""
        r = self._reader
        if isinstance(r, LeanBLFReader):
            # python-can's writer fills the header in when it closes the file (an unclosed one
            # says 0 objects); the size it states is the whole file's
            expected = r.object_count or None
            if expected and self.size < r.file_size:
                return expected, (f"{self.size:,} of the {r.file_size:,} bytes its header "
                                  f"counts (cut short)")
            return expected, ""
        if self.path.suffix.lower() == ".asc" and _asc_cut(self.path):      # not gzipped
            return None, "no 'End TriggerBlock' line at its end (cut short)"
        return None, ""

    def _seek(self, frames: int, offset: int) -> None:
        """Start after the first ``frames`` frames, which begin at byte ``offset`` (a checkpoint's
        place: a BLF container boundary, sought; in other formats the frames are read past)."""
        r = self._reader
        if isinstance(r, LeanBLFReader) and r.objects is not None:
            r.file.seek(offset)
            r.objects = frames
        else:
            skipped = sum(1 for _ in zip(range(frames), r))
            if skipped < frames:
                self.close()
                raise TraceError(f"{self.path}: {skipped:,} frames, fewer than the {frames:,} "
                                 "its checkpoint counts before it")
        self.counts.frames = frames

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
        last_ts, inf = -sys.float_info.max, math.inf
        msg, it = self._first, self._it
        self._first = None
        if msg is None:
            raise RuntimeError("a Trace can be iterated only once")
        stop = self.stop if self.stop is not None else math.inf
        try:
            while counts.frames < stop:
                ts = msg.timestamp
                if not last_ts <= ts < inf:         # nan, inf or back in time: look closer
                    bad = _bad_time(ts, last_ts)
                    if bad:
                        counts.incomplete = f"frame {counts.frames + 1:,}: {bad}"
                        return
                    odd[OUT_OF_ORDER] += 1
                else:
                    last_ts = ts
                counts.frames += 1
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
                    if not counts.incomplete:
                        counts.incomplete = self._short_of_header()
                    return
                except Exception as exc:  # truncated last line/container, garbage at the end
                    counts.incomplete = f"unreadable after frame {counts.frames:,}: " \
                                        f"{_first_line(exc)}"
                    return
        finally:
            self.close()

    def _short_of_header(self) -> str:
        """Why a BLF read to its end is shorter than its header says ("" if it is not)."""
        r = self._reader
        if not isinstance(r, LeanBLFReader) or r.objects is None:
            return ""
        if self.counts.expected and r.objects < self.counts.expected:
            return f"{r.objects:,} of the {self.counts.expected:,} frames its header counts"
        if r._tail.strip(b"\0"):              # python-can keeps an unfinished object there
            return f"ends inside object {r.objects + 1:,} (cut short)"
        return ""

    def close(self) -> None:
        try:
            self._reader.stop()
        except Exception:  # closing a half-read file must not hide the real report
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_trace(path: str | Path, start: tuple[int, int] | None = None,
               stop: int | None = None) -> Trace:
    """Open ``path`` for streaming: from its first frame, or from ``start`` = (frames before,
    their byte offset) (a checkpoint's place), up to frame ``stop`` (counted from the file's
    first; None: its end). :raises TraceError: missing, unknown format, not a trace."""
    return Trace(Path(path), start, stop)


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


def _bad_time(ts: float, last_ts: float) -> str:
    """Why ``ts`` after ``last_ts`` is not a time a trace can hold ("" when it is one)."""
    if not math.isfinite(ts):
        return f"timestamp {ts!r} is not a time"
    if last_ts - ts > BACK_TOLERANCE_S:
        return (f"timestamp {ts:.6f} s goes {last_ts - ts:.3f} s back "
                f"(frames of another recording?)")
    return ""


def _asc_cut(path: Path) -> bool:
    """An ASC file that opens a trigger block and does not close it at its end."""
    with open(path, "rb") as f:
        head = f.read(4096).lower()
        f.seek(max(0, path.stat().st_size - 256))
        tail = f.read().lower()
    return b"begin triggerblock" in head and _ASC_END not in tail


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
