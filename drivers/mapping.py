"""Which DBC signal carries which host domain value: a YAML mapping, so any bench can be driven.

The host drivers only know domain values (speed reference in rad/s, TL in N·m, enable bits,
feedback speed, torque, currents, states). A mapping file binds each to ``FRAME.Signal`` of a
DBC; :mod:`enps_drivers.si` converts by the signal's unit string. The bench's own mapping is
``drivers/bench_mapping.yaml``; a bench whose firmware has its own frames needs only its DBC and
a mapping file of the same shape (example: ``tests/drivers/data/``)::

    dbc: other.dbc                  # relative to the mapping file
    command: {speed_ref: CMD.Speed, tl: CMD.Torque, drive_enable: CMD.Run, ...}
    constants: {CMD.Mode: 2}        # command-frame signals no domain value fills
    drive:   {speed: FB.Speed, torque: FB.Torque, state: FB.Status}
    load:    {torque: LFB.Torque}      # or the DC load as a CiA 402 node:
    # load:  {cia402: {eds: dc_load.eds, node: 2}}   (drivers/cia402.py)
    estop:   {reason: STOP.Code}    # optional
    receipt: {tick: RX.Tick, drained: RX.Count, digest: RX.Last}   # optional: see below
    states:  {FB.Status: {3: RUNNING}}   # optional: raw value -> state name, if the DBC has none

The receipt (HOST_RECEIPT in the bench DBC) is sent after the command every tick and says which
frames the host drained, so that a bus recording determines the host's inputs; without one, a
replay of a bus recording can only take the frames between two commands as one tick's drain.

Every signal of a command frame must be filled by a domain value, a constant, or the E2E
protection (``CRC``/``Counter`` of a frame with ``E2EDataID``); otherwise :class:`ConfigError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from enps_drivers.yamlfile import load_yaml
from enps_drivers.errors import ConfigError, ProtocolError

from enps_drivers.dbc import COUNTER_SIGNAL, CRC_SIGNAL, Protocol, load_protocol
from enps_drivers.si import si_factor

BENCH_MAPPING = Path(__file__).with_name("bench_mapping.yaml")

COMMAND_VALUES = ("tick", "speed_ref", "tl", "drive_enable", "load_enable", "ftc_enable")
REQUIRED_COMMAND = ("speed_ref", "tl", "drive_enable", "load_enable")
DRIVE_VALUES = ("speed", "torque", "state", "open_phase_mask", "ftc_active", "tick_echo",
                "iq_main", "iq_sec", "v_dc", "winding_temp")
LOAD_VALUES = ("i_a", "v_a", "torque", "state", "tick_echo")
ESTOP_VALUES = ("reason",)
RECEIPT_VALUES = ("tick", "drained", "digest")
DIMENSIONLESS = {"tick", "drive_enable", "load_enable", "ftc_enable", "state", "open_phase_mask",
                 "ftc_active", "tick_echo", "reason", "drained", "digest"}
COUNTERS = ("tick", "tick_echo", "drained")     # raw unsigned, wrapping at 2^length
SECTIONS = {"command": COMMAND_VALUES, "drive": DRIVE_VALUES, "load": LOAD_VALUES,
            "estop": ESTOP_VALUES, "receipt": RECEIPT_VALUES}


@dataclass(frozen=True)
class Binding:
    domain: str
    frame: str
    signal: str
    to_si: float                      # SI value = DBC value * to_si
    states: Mapping[int, str] = field(default_factory=dict)  # raw -> name (state signals)
    modulus: int | None = None        # wrapping counters (tick, tick_echo): DBC max + 1


@dataclass(frozen=True)
class DriverMapping:
    path: Path
    protocol: Protocol
    command: tuple[Binding, ...]
    constants: Mapping[str, Mapping[str, float]]   # frame -> signal -> DBC value
    drive: tuple[Binding, ...]
    load: tuple[Binding, ...]
    estop: tuple[Binding, ...]
    receipt: tuple[Binding, ...] = ()
    cia402: Any = None                # enps_drivers.cia402.Cia402Config: the load is a CiA 402 node

    @property
    def command_frames(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(b.frame for b in self.command))

    def frames_of(self, section: str) -> tuple[str, ...]:
        return tuple(dict.fromkeys(b.frame for b in getattr(self, section)))


def load_mapping(path: str | Path | None = None, dbc: str | Path | None = None,
                 eds: str | Path | None = None) -> DriverMapping:
    """Read a mapping file (the bench's own by default); errors name the file and the key.

    ``dbc`` is where its DBC is when not where the file's ``dbc`` key says (a run's manifest
    rebuilds both files from their recorded texts); ``eds`` likewise for a CiA 402 load's EDS."""
    path = Path(path) if path is not None else BENCH_MAPPING
    data = load_yaml(path)
    if not isinstance(data, Mapping):
        raise ConfigError(path, None, "expected a mapping")
    allowed = {"dbc", "constants", "states", *SECTIONS}
    for key in data:
        if key not in allowed:
            raise ConfigError(path, str(key), f"unknown key (expected one of: {', '.join(allowed)})")
    if "dbc" not in data:
        raise ConfigError(path, "dbc", "missing")
    try:
        protocol = load_protocol(Path(dbc) if dbc is not None
                                 else (path.parent / str(data["dbc"])).resolve())
    except ProtocolError as exc:
        raise ConfigError(path, "dbc", str(exc)) from None

    states = _states(path, protocol, data.get("states") or {})
    sections = {}
    cia402 = None
    for section, names in SECTIONS.items():
        entries = data.get(section) or {}
        if not isinstance(entries, Mapping):
            raise ConfigError(path, section, "expected a mapping of value: FRAME.Signal")
        if section == "load" and "cia402" in entries:
            if len(entries) > 1:
                raise ConfigError(path, "load", "a CiA 402 load has no DBC signals: cia402 "
                                                "alone")
            from enps_drivers.cia402 import load_cia402
            cia402 = load_cia402(path, entries["cia402"], eds, protocol)
            entries = {}
        bindings = []
        for domain, target in entries.items():
            key = f"{section}.{domain}"
            if domain not in names:
                raise ConfigError(path, key, f"unknown value (expected one of: {', '.join(names)})")
            frame, signal = _target(path, key, protocol, target)
            bindings.append(_binding(path, key, protocol, domain, frame, signal, states))
        sections[section] = tuple(bindings)
    for required in REQUIRED_COMMAND:
        if required not in {b.domain for b in sections["command"]}:
            raise ConfigError(path, f"command.{required}", "missing")
    if not sections["drive"] and not sections["load"]:
        raise ConfigError(path, "drive", "no feedback mapped for either controller")

    constants: dict[str, dict[str, float]] = {}
    for target, value in (data.get("constants") or {}).items():
        frame, signal = _target(path, f"constants.{target}", protocol, target)
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ConfigError(path, f"constants.{target}", f"expected a number, got {value!r}")
        constants.setdefault(frame, {})[signal] = value
    _check_command_complete(path, protocol, sections["command"], constants)
    return DriverMapping(path=path, protocol=protocol, command=sections["command"],
                         constants=MappingProxyType(constants), drive=sections["drive"],
                         load=sections["load"], estop=sections["estop"],
                         receipt=_receipt(path, protocol, sections["receipt"]), cia402=cia402)


def _target(path, key, protocol: Protocol, target: Any) -> tuple[str, str]:
    if not isinstance(target, str) or target.count(".") != 1:
        raise ConfigError(path, key, f"expected FRAME.Signal, got {target!r}")
    frame, signal = target.split(".")
    try:
        spec = protocol.frame(frame)
    except ProtocolError:
        raise ConfigError(path, key, f"no frame {frame} in {protocol.path.name}") from None
    if signal not in {s.name for s in spec.signals}:
        raise ConfigError(path, key, f"frame {frame} has no signal {signal}")
    return frame, signal


def _states(path, protocol, data) -> dict[tuple[str, str], dict[int, str]]:
    out = {}
    for target, table in data.items():
        frame, signal = _target(path, f"states.{target}", protocol, target)
        if not isinstance(table, Mapping):
            raise ConfigError(path, f"states.{target}", "expected raw value: NAME")
        out[(frame, signal)] = {int(k): str(v) for k, v in table.items()}
    return out


def _binding(path, key, protocol, domain, frame, signal, states) -> Binding:
    sig = protocol.frame(frame).signal(signal)
    if domain in DIMENSIONLESS:
        to_si = 1.0
    else:
        try:
            to_si = si_factor(sig.unit, f"{protocol.path.name}: {frame}.{signal}")
        except ProtocolError as exc:
            raise ConfigError(path, key, str(exc)) from None
    table = (states.get((frame, signal)) or dict(sig.choices)) if domain == "state" else {}
    modulus = None
    if domain in COUNTERS or domain == "digest":
        if sig.scale != 1 or sig.offset != 0 or sig.signed:
            raise ConfigError(path, key, f"{frame}.{signal}: a {domain} must be a raw unsigned "
                                         "integer")
    if domain in COUNTERS:
        modulus = 1 << sig.length
    return Binding(domain, frame, signal, to_si, MappingProxyType(table), modulus)


def _receipt(path, protocol, bindings: tuple[Binding, ...]) -> tuple[Binding, ...]:
    """The receipt's bindings: all three values in one frame that they fill, or none."""
    if not bindings:
        return ()
    missing = [d for d in RECEIPT_VALUES if d not in {b.domain for b in bindings}]
    if missing:
        raise ConfigError(path, f"receipt.{missing[0]}", "missing")
    if len({b.frame for b in bindings}) > 1:
        raise ConfigError(path, "receipt", "all its values must be in one frame")
    spec = protocol.frame(bindings[0].frame)
    filled = {b.signal for b in bindings} | ({CRC_SIGNAL, COUNTER_SIGNAL} if spec.protected else set())
    left = [s.name for s in spec.signals if s.name not in filled]
    if left:
        raise ConfigError(path, "receipt", f"{spec.name}.{left[0]} is not filled by a receipt value")
    return bindings


def _check_command_complete(path, protocol, bindings, constants) -> None:
    filled: dict[str, set[str]] = {}
    for b in bindings:
        filled.setdefault(b.frame, set()).add(b.signal)
    for frame, signals in filled.items():
        spec = protocol.frame(frame)
        if spec.protected:
            signals |= {CRC_SIGNAL, COUNTER_SIGNAL}
        signals |= set(constants.get(frame, {}))
        for s in spec.signals:
            if s.name not in signals:
                raise ConfigError(path, "constants", f"{frame}.{s.name} is not filled by a "
                                                     "command value or a constant")
