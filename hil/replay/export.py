"""``replay export``: a trace's frames decoded by the bench DBC, to CSV or ASAM MDF4.

CSV: one row per frame — time, ID, frame name, direction as recorded, DBC sender, a check
(``ok``, ``bad CRC``, ``wrong DLC``, ``unknown ID``, ``error frame``...), the raw payload in hex,
then one column per DBC signal (``FRAME.Signal_unit``), filled for the frame's own signals.
Frames the DBC does not know are kept with their raw payload, never dropped.

MF4 (asammdf): every frame in ASAM's bus-logging layout (the ``CAN_DataFrame``,
``CAN_ErrorFrame`` and ``CAN_RemoteFrame`` groups, as python-can's MF4 writer lays them out and
its reader, hence ``hil replay check``, reads them back) and beside them one channel group per
DBC frame (its signals, physical values, DBC units; a value table as a value-to-text
conversion, so a reader shows RUNNING where the frame says 2).
The measurement starts at the trace's first frame (the header's start time, UTC) and every time
axis counts seconds from it, as CANape and asammdf users expect. Written in chunks, so memory
stays bounded whatever the trace length.

Decoding uses the project's codec, which is generated from the DBC and proven byte-identical to
cantools (tests/drivers/test_codec.py); frames it cannot express fall back to cantools itself.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
from can.util import len2dlc

from enps_drivers.codec import Codec
from hil.errors import ConfigError
from hil.replay.source import TraceCounts, open_trace, with_progress

EXPORT_FORMATS = (".csv", ".mf4")
_CHUNK = 8192


def _column(frame: str, signal: str, unit: str) -> str:
    u = unit.replace(".", "").replace("/", "_per_").replace(" ", "")
    return f"{frame}.{signal}_{u}" if u else f"{frame}.{signal}"


def classify(codec: Codec, msg) -> str:
    """Why a frame is or is not decoded (``ok`` when decoded and its CRC is right)."""
    if msg.is_error_frame:
        return "error frame"
    if msg.is_remote_frame:
        return "remote frame"
    fc = codec.by_id.get(msg.arbitration_id)
    if fc is None or msg.is_extended_id != fc.spec.extended:
        return "unknown ID"
    if msg.is_fd and not fc.spec.message.is_fd:
        return "FD frame"
    data = bytes(msg.data)
    if len(data) != fc.spec.dlc:
        return "wrong DLC"
    if fc.spec.protected and data[fc.spec.crc_byte] != fc.crc(data):
        return "bad CRC"
    return "ok"


@dataclass
class ExportResult:
    path: Path
    frames: int = 0
    decoded: int = 0
    raw: int = 0
    checks: dict = field(default_factory=dict)
    counts: TraceCounts = field(default_factory=TraceCounts)

    def lines(self) -> list[str]:
        odd = ", ".join(f"{n:,} {k}" for k, n in sorted(self.checks.items()) if k != "ok")
        out = [f"{self.path}: {self.frames:,} frames ({self.decoded:,} decoded, {self.raw:,} kept "
               f"raw)" + (f"; {odd}" if odd else "")]
        out += [f"trace: {x}" for x in self.counts.lines()]
        return out


def export(trace: str | Path, to: str | Path, codec: Codec | None = None,
           progress: Callable[[int, int], None] | None = None) -> ExportResult:
    """Decode ``trace`` into ``to`` (.csv or .mf4).

    :raises ConfigError: unknown output suffix, a folder that is not there, the trace itself,
        a file that cannot be written, or asammdf missing for .mf4
    :raises TraceError: not a readable trace
    """
    to, trace = Path(to), Path(trace)
    suffix = to.suffix.lower()
    if suffix not in EXPORT_FORMATS:
        raise ConfigError(to, None, f"unknown export format {to.suffix!r} "
                                    f"(expected one of: {', '.join(EXPORT_FORMATS)})")
    if not to.parent.is_dir():
        raise ConfigError(to, None, f"no folder {str(to.parent)!r} to write into")
    if to.exists() and trace.exists() and to.resolve() == trace.resolve():
        raise ConfigError(to, None, "is the trace being exported (it would be overwritten)")
    codec = codec or Codec()
    src = open_trace(trace)
    frames = with_progress(src, progress) if progress is not None else iter(src)
    res = ExportResult(to, counts=src.counts)
    try:
        if suffix == ".csv":
            _to_csv(frames, to, codec, res)
        else:
            _to_mf4(frames, to, codec, res)
    except OSError as exc:           # a read-only folder, a full disk, a folder of that name
        raise ConfigError(to, None, f"cannot write: {exc.strerror or exc}") from None
    finally:
        src.close()
    return res


def _decoded(codec: Codec, msg, res: ExportResult):
    """(check, frame codec or None, values or None) of one frame, counted in ``res``."""
    res.frames += 1
    check = classify(codec, msg)
    res.checks[check] = res.checks.get(check, 0) + 1
    if check in ("ok", "bad CRC"):      # a bad CRC still shows what the frame said
        fc = codec.by_id[msg.arbitration_id]
        res.decoded += 1
        return check, fc, fc.decode(bytes(msg.data))
    res.raw += 1
    return check, None, None


def _to_csv(frames: Iterable, to: Path, codec: Codec, res: ExportResult) -> None:
    columns = []
    index = {}
    for fc in codec.frames.values():
        for s in fc.spec.signals:
            index[(fc.frame_id, s.name)] = len(columns)
            columns.append(_column(fc.name, s.name, s.unit))
    senders = {fc.frame_id: "/".join(fc.spec.senders) for fc in codec.frames.values()}
    head = ["t_s", "id", "name", "direction", "sender", "check", "dlc", "data"]
    n_sig = len(columns)
    with open(to, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(head + columns)
        for msg in frames:
            check, fc, values = _decoded(codec, msg, res)
            fid = msg.arbitration_id
            row = [repr(msg.timestamp), f"0x{fid:03X}" if not msg.is_extended_id else f"0x{fid:08X}",
                   fc.name if fc is not None else "", "rx" if msg.is_rx else "tx",
                   senders.get(fid, "") if fc is not None else "", check, msg.dlc,
                   bytes(msg.data).hex()]
            sig = [""] * n_sig
            if values is not None:
                for name, v in values.items():
                    sig[index[(fid, name)]] = f"{v:.9g}"
            w.writerow(row + sig)


def _value_to_text(choices) -> dict | None:
    """A DBC value table as asammdf's value-to-text conversion (None: no table)."""
    if not choices:
        return None
    conv = {}
    for i, (value, text) in enumerate(sorted(choices.items())):
        conv[f"val_{i}"], conv[f"text_{i}"] = value, text.encode()
    return {**conv, "default": b""}


class _Mf4Group:
    def __init__(self, names: list[str], dtypes: list):
        self.names, self.dtypes = names, dtypes
        self.t: list[float] = []
        self.cols: list[list] = [[] for _ in names]
        self.index: int | None = None

    def add(self, t: float, values: list) -> None:
        self.t.append(t)
        for col, v in zip(self.cols, values):
            col.append(v)


class _BusLog:
    """The frames as ASAM MDF's bus-logging groups, in python-can's layout (its dtypes), written
    a chunk at a time."""

    def __init__(self, mdf):
        from asammdf import Signal
        from asammdf.blocks.v4_blocks import SourceInformation
        from asammdf.blocks.v4_constants import BUS_TYPE_CAN, SOURCE_BUS
        from can.io.mf4 import ERR_DTYPE, RTR_DTYPE, STD_DTYPE

        self.mdf = mdf
        self.kinds = {}
        for name, dtype in (("CAN_DataFrame", STD_DTYPE), ("CAN_ErrorFrame", ERR_DTYPE),
                            ("CAN_RemoteFrame", RTR_DTYPE)):
            mdf.append(Signal(name=name, samples=np.array([], dtype=dtype),
                              timestamps=np.array([], dtype="<f8"),
                              source=SourceInformation(source_type=SOURCE_BUS, bus_type=BUS_TYPE_CAN)))
            self.kinds[name] = (len(mdf.groups) - 1, np.zeros(_CHUNK, dtype=dtype), [])

    def add(self, msg, t: float) -> None:
        name = "CAN_ErrorFrame" if msg.is_error_frame else \
            "CAN_RemoteFrame" if msg.is_remote_frame else "CAN_DataFrame"
        _, rows, times = self.kinds[name]
        row = rows[len(times)]
        row[f"{name}.ID"] = msg.arbitration_id
        row[f"{name}.IDE"] = int(msg.is_extended_id)
        row[f"{name}.Dir"] = 0 if msg.is_rx else 1             # 0 Rx, 1 Tx
        row[f"{name}.DLC"] = msg.dlc if not msg.is_fd else len2dlc(msg.dlc)
        data = bytes(msg.data)[:64]
        row[f"{name}.DataLength"] = len(data) if name != "CAN_RemoteFrame" else msg.dlc
        if name != "CAN_RemoteFrame":
            row[f"{name}.DataBytes"][:len(data)] = np.frombuffer(data, dtype=np.uint8)
            row[f"{name}.EDL"] = int(msg.is_fd)
            row[f"{name}.BRS"] = int(msg.bitrate_switch)
            row[f"{name}.ESI"] = int(msg.error_state_indicator)
        times.append(t)
        if len(times) == _CHUNK:
            self._flush(name)

    def flush(self) -> None:
        for name in self.kinds:
            self._flush(name)

    def _flush(self, name: str) -> None:
        index, rows, times = self.kinds[name]
        if times:
            self.mdf.extend(index, [(np.asarray(times, dtype="<f8"), None),
                                    (rows[:len(times)].copy(), None)])
            rows[:] = 0
            times.clear()


def _to_mf4(frames: Iterable, to: Path, codec: Codec, res: ExportResult) -> None:
    try:
        from asammdf import MDF, Signal
    except ImportError:
        raise ConfigError(to, None, "MF4 export needs asammdf (pip install asammdf)") from None
    mdf = MDF(version="4.10")
    groups: dict[int, _Mf4Group] = {}
    units, conversions = {}, {}
    for fc in codec.frames.values():
        names = [f"{fc.name}.{s.name}" for s in fc.spec.signals]
        groups[fc.frame_id] = _Mf4Group(names, [np.int64 if s.choices else np.float64
                                                for s in fc.spec.signals])
        units[fc.frame_id] = [s.unit for s in fc.spec.signals]
        conversions[fc.frame_id] = [_value_to_text(s.choices) for s in fc.spec.signals]
    bus_log = _BusLog(mdf)
    order = {fc.frame_id: [s.name for s in fc.spec.signals] for fc in codec.frames.values()}
    acq = {fc.frame_id: fc.name for fc in codec.frames.values()}

    def flush(key, g: _Mf4Group) -> None:
        if not g.t:
            return
        t = np.asarray(g.t, dtype=np.float64) - t0
        cols = [np.asarray(c, dtype=d) for c, d in zip(g.cols, g.dtypes)]
        if g.index is None:
            unit = units.get(key, [""] * len(g.names))
            conv = conversions.get(key, [None] * len(g.names))
            sigs = [Signal(c, t, name=n, unit=u, conversion=k)
                    for c, n, u, k in zip(cols, g.names, unit, conv)]
            mdf.append(sigs, acq_name=acq[key])
            g.index = len(mdf.groups) - 1
        else:
            mdf.extend(g.index, [(t, None)] + [(c, None) for c in cols])
        g.t.clear()
        for c in g.cols:
            c.clear()

    t0 = None
    for msg in frames:
        if t0 is None:               # the measurement starts with the first frame
            t0 = msg.timestamp
            mdf.header.start_time = datetime.fromtimestamp(t0, timezone.utc)
        bus_log.add(msg, msg.timestamp - t0)
        _check, fc, values = _decoded(codec, msg, res)
        if fc is not None:
            g = groups[fc.frame_id]
            g.add(msg.timestamp, [values[n] for n in order[fc.frame_id]])
            if len(g.t) >= _CHUNK:
                flush(fc.frame_id, g)
    for key, g in groups.items():
        flush(key, g)
    bus_log.flush()
    mdf.save(to, overwrite=True)
    mdf.close()
