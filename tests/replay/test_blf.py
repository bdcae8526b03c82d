"""The lean BLF reader yields what python-can's BLFReader yields (the oracle), message for
message and attribute for attribute, on every object type python-can's writer produces."""

from __future__ import annotations

import random
import struct
from pathlib import Path

import can
import pytest
from can.io import blf

from hil.replay.blf import LeanBLFReader
from hil.replay.source import open_trace

SLOTS = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame",
         "channel", "is_fd", "is_rx", "bitrate_switch", "error_state_indicator", "data", "dlc")


def _messages(n: int, seed: int = 7, start: float = 0.0) -> list[can.Message]:
    """Random frames of every kind; ``start`` 0 gives timestamps relative to the file start (a
    SIL trace), a Unix time absolute ones (the file header then carries the start)."""
    rnd = random.Random(seed)
    out = []
    t = start + rnd.random()
    for i in range(n):
        t += rnd.choice((1e-9, 3.7e-6, 1e-3, 0.25))
        kind = rnd.random()
        ext = rnd.random() < 0.2
        ident = rnd.getrandbits(29 if ext else 11)
        common = dict(timestamp=t, arbitration_id=ident, is_extended_id=ext,
                      is_rx=rnd.random() < 0.6, channel=rnd.choice((None, 0, 1)))
        if kind < 0.05:
            out.append(can.Message(is_error_frame=True, **common))
        elif kind < 0.10:
            out.append(can.Message(is_remote_frame=True, dlc=rnd.randrange(9), **common))
        elif kind < 0.15:
            size = rnd.choice((0, 8, 12, 16, 24, 32, 48, 64))
            out.append(can.Message(is_fd=True, data=rnd.randbytes(size),
                                   bitrate_switch=rnd.random() < 0.5,
                                   error_state_indicator=rnd.random() < 0.5, **common))
        else:
            out.append(can.Message(data=rnd.randbytes(rnd.randrange(9)), **common))
    return out


def _write(path: Path, msgs, container: int = 128 * 1024, level: int = -1,
           markers: bool = True) -> Path:
    with can.BLFWriter(str(path), compression_level=level) as w:
        w.max_container_size = container       # small: objects straddle containers
        for i, m in enumerate(msgs):
            w.on_message_received(m)
            if markers and i % 97 == 0:        # GLOBAL_MARKER objects of odd lengths (padding)
                w.log_event("x" * (i % 7), m.timestamp)
    return path


def _read_all(reader_cls, path: Path):
    out, error = [], None
    try:
        for m in reader_cls(str(path)):
            out.append(m)
    except Exception as exc:  # the oracle's own failure is part of what must match
        error = type(exc)
    return out, error


def _same(path: Path) -> int:
    (ref, ref_err), (got, got_err) = _read_all(blf.BLFReader, path), _read_all(LeanBLFReader, path)
    assert got_err == ref_err
    assert len(got) == len(ref)
    for a, b in zip(ref, got):
        for s in SLOTS:
            va, vb = getattr(a, s), getattr(b, s)
            assert type(va) is type(vb) and va == vb, (s, a, b)
    return len(ref)


@pytest.mark.parametrize("container,level,start", [(128 * 1024, -1, 0.0), (997, -1, 0.0),
                                                   (1500, 0, 1_700_000_000.0)])
def test_every_writer_object_type_reads_as_python_can_reads_it(tmp_path, container, level, start):
    msgs = _messages(3000, start=start)
    assert _same(_write(tmp_path / "a.blf", msgs, container, level)) == len(msgs)


def test_can_message2_and_ten_microsecond_timestamps(tmp_path):
    # an uncompressed file patched in place: some CAN_MESSAGE objects become CAN_MESSAGE2, some
    # timestamps 10 µs units (types python-can reads but its writer does not produce)
    path = _write(tmp_path / "b.blf", _messages(800, seed=3), container=4096, level=0,
                  markers=False)
    raw = bytearray(path.read_bytes())
    pos, patched = 0, 0
    while (pos := raw.find(b"LOBJ", pos + 1)) >= 0:
        _, _, version, size, kind = blf.OBJ_HEADER_BASE_STRUCT.unpack_from(raw, pos)
        if kind == blf.CAN_MESSAGE and version == 1 and pos + size <= len(raw):
            patched += 1
            if patched % 3 == 0:
                struct.pack_into("<L", raw, pos + 12, blf.CAN_MESSAGE2)
            if patched % 5 == 0:
                struct.pack_into("<L", raw, pos + 16, blf.TIME_TEN_MICS)
    assert patched > 100
    path.write_bytes(bytes(raw))
    _same(path)


@pytest.mark.parametrize("cut", [1, 100, 333, 4097])
def test_truncated_file_ends_as_python_can_ends(tmp_path, cut):
    path = _write(tmp_path / "c.blf", _messages(2000, seed=5), container=2048)
    raw = path.read_bytes()
    path.write_bytes(raw[:-cut])
    _same(path)


def test_trace_uses_the_lean_reader_for_blf(tmp_path):
    path = _write(tmp_path / "d.blf", _messages(50))
    trace = open_trace(path)
    try:
        assert isinstance(trace._reader, LeanBLFReader)
    finally:
        trace.close()
