"""The CAN database: load a DBC with cantools and describe each frame as a plain, frozen spec.

Everything the drivers know about the wire (IDs, bit positions, scaling, ranges, units, cycle
times, E2E data IDs) comes from here, read from the DBC; no other module states any of it.

Conventions the bench DBC follows and :func:`load_protocol` checks:
- a frame with the message attribute ``E2EDataID`` > 0 is E2E-protected (AUTOSAR profile 1): it
  has an 8-bit, byte-aligned unsigned signal ``CRC`` and a 4-bit unsigned signal ``Counter``
  whose DBC maximum + 1 is the counter modulus (15 for profile 1);
- ``CycleTicks`` (message attribute) is the period in host ticks, 0 for an event frame;
  ``GenMsgCycleTime`` is the same period in ms at the network attribute ``NominalTickRate``;
- network attribute ``Baudrate`` is the default bit rate.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import cantools

from enps_drivers.errors import ProtocolError

BENCH_DBC = Path(__file__).with_name("bench.dbc")
CRC_SIGNAL = "CRC"
COUNTER_SIGNAL = "Counter"


@dataclass(frozen=True)
class SignalSpec:
    name: str
    start: int            # cantools start bit (Intel: LSB position in the 64-bit little-endian word)
    length: int
    signed: bool
    little_endian: bool
    is_float: bool
    scale: float
    offset: float
    minimum: float | None
    maximum: float | None
    unit: str             # "" when the DBC has none
    choices: Mapping[int, str]
    receivers: tuple[str, ...]
    comment: str


@dataclass(frozen=True)
class FrameSpec:
    name: str
    frame_id: int
    dlc: int
    extended: bool
    senders: tuple[str, ...]
    receivers: tuple[str, ...]
    signals: tuple[SignalSpec, ...]
    cycle_ticks: int      # 0: event frame
    cycle_time_ms: int | None
    data_id: int | None   # E2E profile 1 data ID; None: unprotected
    comment: str
    message: cantools.database.can.Message = field(repr=False, compare=False)

    @property
    def protected(self) -> bool:
        return self.data_id is not None

    @property
    def cyclic(self) -> bool:
        return self.cycle_ticks > 0

    def signal(self, name: str) -> SignalSpec:
        for s in self.signals:
            if s.name == name:
                return s
        raise KeyError(f"{self.name} has no signal {name!r}")

    @property
    def crc_byte(self) -> int:
        return self.signal(CRC_SIGNAL).start // 8

    @property
    def counter_modulus(self) -> int:
        return int(self.signal(COUNTER_SIGNAL).maximum) + 1


@dataclass(frozen=True)
class Protocol:
    """All frames of one DBC, by name and by ID, plus its network attributes."""

    path: Path
    frames: tuple[FrameSpec, ...]
    nodes: tuple[str, ...]
    baudrate: int | None
    nominal_tick_rate: int | None
    comment: str
    database: cantools.database.Database = field(repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_by_name", MappingProxyType({f.name: f for f in self.frames}))
        object.__setattr__(self, "_by_id", MappingProxyType({f.frame_id: f for f in self.frames}))

    def frame(self, name: str) -> FrameSpec:
        try:
            return self._by_name[name]
        except KeyError:
            raise ProtocolError(None, f"{self.path.name}: no frame named {name}") from None

    def has(self, name: str) -> bool:
        return name in self._by_name

    def by_id(self, frame_id: int) -> FrameSpec | None:
        return self._by_id.get(frame_id)

    def sent_by(self, node: str) -> tuple[FrameSpec, ...]:
        return tuple(f for f in self.frames if node in f.senders)

    def received_by(self, node: str) -> tuple[FrameSpec, ...]:
        return tuple(f for f in self.frames if node in f.receivers)


def protocol_number(protocol: Protocol) -> int | None:
    """The bench protocol version: the number ending the DBC's VERSION string
    ("enps-hil bench protocol 2" → 2), what VERSION_REQ's answers must carry; None without one."""
    words = (protocol.database.version or "").split()
    return int(words[-1]) if words and words[-1].isdigit() else None


def _attr(obj, name: str):
    attrs = obj.dbc.attributes if obj.dbc is not None else {}
    return attrs[name].value if name in attrs else None


def _signal_spec(sig) -> SignalSpec:
    choices = {int(k): str(v) for k, v in (sig.choices or {}).items()}
    return SignalSpec(
        name=sig.name, start=sig.start, length=sig.length, signed=sig.is_signed,
        little_endian=sig.byte_order == "little_endian", is_float=sig.is_float,
        scale=sig.scale, offset=sig.offset, minimum=sig.minimum, maximum=sig.maximum,
        unit=sig.unit or "", choices=MappingProxyType(choices),
        receivers=tuple(sig.receivers), comment=sig.comment or "",
    )


def _frame_spec(msg, where: str) -> FrameSpec:
    if msg.is_fd or msg.is_container or any(s.multiplexer_ids for s in msg.signals):
        raise ProtocolError(msg.frame_id, f"{where}: {msg.name}: only classic, plain frames")
    data_id = _attr(msg, "E2EDataID") or None
    signals = tuple(_signal_spec(s) for s in msg.signals)
    receivers = tuple(sorted({r for s in msg.signals for r in s.receivers}))
    spec = FrameSpec(
        name=msg.name, frame_id=msg.frame_id, dlc=msg.length, extended=msg.is_extended_frame,
        senders=tuple(msg.senders), receivers=receivers, signals=signals,
        cycle_ticks=int(_attr(msg, "CycleTicks") or 0), cycle_time_ms=msg.cycle_time,
        data_id=data_id, comment=msg.comment or "", message=msg,
    )
    if data_id is not None:
        _check_e2e(spec, where)
    return spec


def _check_e2e(spec: FrameSpec, where: str) -> None:
    def bad(reason):
        return ProtocolError(spec.frame_id, f"{where}: {spec.name}: {reason}")
    names = {s.name for s in spec.signals}
    if CRC_SIGNAL not in names or COUNTER_SIGNAL not in names:
        raise bad(f"an E2E frame needs signals {CRC_SIGNAL} and {COUNTER_SIGNAL}")
    crc, counter = spec.signal(CRC_SIGNAL), spec.signal(COUNTER_SIGNAL)
    if not (crc.little_endian and crc.length == 8 and crc.start % 8 == 0 and not crc.signed):
        raise bad("CRC must be one whole unsigned byte")
    if not (counter.length == 4 and not counter.signed and counter.maximum is not None):
        raise bad("Counter must be a 4-bit unsigned signal with a maximum")
    if crc.scale != 1 or crc.offset != 0 or counter.scale != 1 or counter.offset != 0:
        raise bad("CRC and Counter must be raw (scale 1, offset 0)")


def load_protocol(path: str | Path | None = None) -> Protocol:
    """Load and check a DBC (the bench DBC by default). Cached per path: it is immutable."""
    return _load(Path(path).resolve() if path is not None else BENCH_DBC)


@lru_cache(maxsize=8)
def _load(path: Path) -> Protocol:
    where = path.name
    log = logging.getLogger("cantools")
    caught: list[logging.LogRecord] = []

    class _Catch(logging.Handler):
        def emit(self, record):
            if record.levelno >= logging.WARNING:
                caught.append(record)

    handler = _Catch()
    log.addHandler(handler)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            db = cantools.database.load_file(str(path), database_format="dbc", strict=True)
    except FileNotFoundError:
        raise ProtocolError(None, f"{path}: no such CAN database") from None
    except Exception as exc:  # cantools raises several kinds (ParseError, UnsupportedDatabase...)
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ProtocolError(None, f"{path}: not a valid DBC: {first}") from None
    finally:
        log.removeHandler(handler)
    if caught:  # cantools only logs duplicate IDs/names, and keeps the last one
        raise ProtocolError(None, f"{path}: {caught[0].getMessage()}")
    ids = [m.frame_id for m in db.messages]
    names = [m.name for m in db.messages]
    if len(set(ids)) != len(ids) or len(set(names)) != len(names):
        raise ProtocolError(None, f"{path}: duplicate frame IDs or names")
    frames = tuple(_frame_spec(m, where) for m in db.messages)
    return Protocol(
        path=path, frames=frames, nodes=tuple(n.name for n in db.nodes),
        baudrate=_attr(db, "Baudrate"), nominal_tick_rate=_attr(db, "NominalTickRate"),
        comment=_db_comment(path), database=db,
    )


def _db_comment(path: Path) -> str:
    # cantools does not keep the network comment (CM_ "..."); read it from the file itself
    for line in path.read_text(encoding="latin-1").splitlines():
        if line.startswith('CM_ "'):
            return line[5:line.rindex('"')]
    return ""
