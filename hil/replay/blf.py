"""A faster BLF reader: python-can's own, with a lean path for the one object a host trace is
made of.

python-can's :class:`can.io.blf.BLFReader` spends most of its time per frame on two things: the
timestamp (``float(Decimal(t) * Decimal("1e-9"))``) and ``can.Message(**keywords)``. For a
classic CAN frame (object types CAN_MESSAGE and CAN_MESSAGE2, object header version 1, which is
every frame ``hil run`` writes) :class:`LeanBLFReader` reads the object header and the frame in
one ``unpack_from`` and fills a ``can.Message`` slot by slot. Every other object (error frames,
FD frames, header version 2, markers, unknown types, anything malformed) is handed, one object
at a time, to python-can's own parser, so what this reader yields is what ``can.BLFReader``
yields, message for message (tests/replay/test_blf.py compares them on every object type
python-can's writer produces). The file header, the containers and the objects that straddle
two containers are python-can's code, untouched.

The timestamp: python-can computes the exact decimal t·10⁻⁹ (or t·10⁻⁵) and rounds it once to
a float. For an integer t < 2⁵³ the float ``t / 1e9`` is that same value: t and 10⁹ are exact
floats and IEEE division rounds the exact quotient once. Larger t (over 104 days in ns) go to
python-can's parser.

The reader counts the objects it has read whole (``objects``), so a file can be compared with
the object count its header states (:mod:`hil.replay.source`).
"""

from __future__ import annotations

import struct
from typing import Iterator

import can
from can.io import blf as _blf

# object header base (signature, header size, header version, object size, object type), the
# version-1 header (flags, client index, object version, timestamp) and the CAN_MESSAGE body
# (channel, flags, dlc, ID, data): the layouts of can.io.blf's OBJ_HEADER_BASE_STRUCT,
# OBJ_HEADER_V1_STRUCT and CAN_MSG_STRUCT, back to back
_CLASSIC_V1 = struct.Struct("<4sHHLL" "LHHQ" "HBBL8s")
_CLASSIC_TYPES = (_blf.CAN_MESSAGE, _blf.CAN_MESSAGE2)
_EXACT_TICKS = 1 << 53                       # integers a float holds exactly
_ID_MASK, _EXT = 0x1FFFFFFF, _blf.CAN_MSG_EXT
_REMOTE, _TX = _blf.REMOTE_FLAG, _blf.DIR
_TEN_MICS = _blf.TIME_TEN_MICS
# the attributes Message.__init__ sets; another python-can that adds one makes the lean path
# step aside (every object then goes to python-can's parser) rather than yield half-built frames
_MESSAGE_SLOTS = {"timestamp", "arbitration_id", "is_extended_id", "is_remote_frame",
                  "is_error_frame", "channel", "is_fd", "is_rx", "bitrate_switch",
                  "error_state_indicator", "data", "dlc"}
_LEAN = set(can.Message.__slots__) - {"__weakref__"} == _MESSAGE_SLOTS


class LeanBLFReader(_blf.BLFReader):
    """``can.BLFReader`` with a lean path for classic frames (see the module docstring)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.objects: int | None = 0 if _LEAN else None   # objects read whole so far

    def _parse_data(self, data: bytes) -> Iterator[can.Message]:
        if not _LEAN:
            yield from super()._parse_data(data)
            return
        unpack, size = _CLASSIC_V1.unpack_from, _CLASSIC_V1.size
        parse_one = super()._parse_data
        new, Message = can.Message.__new__, can.Message
        start = self.start_timestamp
        max_pos = len(data)
        pos = n = 0                                  # n: objects read whole in this container
        while True:
            self._pos = here = pos                   # where a tail would be kept from
            if not data.startswith(b"LOBJ", pos):    # padding before the object (as python-can)
                try:
                    pos = data.index(b"LOBJ", pos, pos + 8)
                except ValueError:
                    if pos + 8 > max_pos:
                        self.objects += n
                        return
                    raise _blf.BLFParseError("Could not find next object") from None
            if pos + size <= max_pos:
                (_, _, version, obj_size, obj_type, tflags, _, _, ticks,
                 channel, flags, dlc, can_id, payload) = unpack(data, pos)
            else:                                    # too short to read as a classic frame
                version = obj_type = ticks = 0
                obj_size = _blf.OBJ_HEADER_BASE_STRUCT.unpack_from(data, pos)[3] \
                    if pos + 16 <= max_pos else max_pos + 1
            next_pos = pos + obj_size
            if next_pos > max_pos:                   # continues in the next container
                self.objects += n
                return
            if version == 1 and obj_type in _CLASSIC_TYPES and obj_size >= size \
                    and ticks < _EXACT_TICKS:
                m = new(Message)
                m.timestamp = (ticks / 1e5 if tflags == _TEN_MICS else ticks / 1e9) + start
                m.arbitration_id = can_id & _ID_MASK
                m.is_extended_id = bool(can_id & _EXT)
                m.is_remote_frame = remote = bool(flags & _REMOTE)
                m.is_error_frame = False
                m.channel = channel - 1
                m.is_fd = False
                m.is_rx = not flags & _TX
                m.bitrate_switch = False
                m.error_state_indicator = False
                m.data = bytearray() if remote else \
                    bytearray(payload if dlc == 8 else payload[:dlc])
                m.dlc = dlc
                n += 1
                yield m
            else:                                    # python-can parses this one object
                n += 1
                try:
                    yield from parse_one(data[pos:next_pos])
                finally:
                    self._pos = here                 # its parser moved _pos inside the slice
            pos = next_pos
