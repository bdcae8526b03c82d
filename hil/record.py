"""Recording a run: every frame the host sent and received, in the order it processed them,
through python-can's writers (BLF by default, ASC or candump ``.log``), flushed at a bounded
interval so a crash loses at most that interval and the file stays readable.

Direction is kept in the frame (``is_rx``); the host writes, per tick, the frames it drained and
then the HOST_CMD it sent, so a replay finds each tick's inputs just before its command.
"""

from __future__ import annotations

import csv
from pathlib import Path

from hil.errors import ConfigError

FRAME_FORMATS = ("blf", "asc", "log")
# python-can's BLFWriter compresses a container when it holds 128 kB, at zlib's default level:
# 1.9 ms inside one tick here. 16 kB at level 1 costs ~50 µs (about every 100 ticks at 1 kHz)
# for files ~20 % larger (measured 2026-12-13 on BLF CAN_MESSAGE objects).
BLF_WRITER_OPTIONS = {"compression_level": 1, "max_container_size": 16 * 1024}


class FrameRecorder:
    """Write frames to ``path`` (format from its suffix); ``flush()`` pushes them to the OS."""

    def __init__(self, path: Path):
        suffix = path.suffix.lstrip(".")
        if suffix not in FRAME_FORMATS:
            raise ConfigError(path, None, f"unknown frame log format {suffix!r} "
                                          f"(expected one of: {', '.join(FRAME_FORMATS)})")
        import can  # here, not at the top: FRAME_FORMATS is read by `hil run --help`

        self.path = path
        self._writer = can.Logger(str(path), **(BLF_WRITER_OPTIONS if suffix == "blf" else {}))
        self.count = 0
        self._closed = False

    def write(self, msg: can.Message, is_rx: bool) -> None:
        msg.is_rx = is_rx
        self._writer.on_message_received(msg)
        self.count += 1

    def flush(self) -> None:
        """Make everything written so far durable in the file (readable after a kill -9)."""
        writer = self._writer
        # python-can's BLFWriter buffers a compressed container until it is full; _flush()
        # writes it out (python-can 4.x). Text writers only need the file flushed.
        container_flush = getattr(writer, "_flush", None)
        if container_flush is not None:
            container_flush()
        writer.file.flush()

    def boundary(self) -> tuple[int, int]:
        """Write out everything buffered and say where the next frame will start: (frames
        written so far, byte offset). In a BLF that offset begins a container of its own, so a
        reader can seek there (a checkpoint's place in the trace: hil.host.checkpoint)."""
        writer = self._writer
        container_flush = getattr(writer, "_flush", None)
        if container_flush is not None:
            while writer._buffer_size:      # a full container keeps its overflow: flush it too
                container_flush()
        writer.file.flush()
        return self.count, writer.file.tell()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._writer.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class CsvStream:
    """A CSV file written row by row with a header, flushed on demand."""

    def __init__(self, path: Path, columns: tuple[str, ...], fmt: str = "%.9g"):
        self.path, self.columns = path, columns
        self._file = open(path, "w", encoding="utf-8", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(columns)
        self._fmt = fmt

    def write(self, row) -> None:
        fmt = self._fmt
        self._csv.writerow([x if isinstance(x, (int, str)) else fmt % x for x in row])

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
