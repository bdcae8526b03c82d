"""The DC load as a CiA 402 drive in cyclic synchronous torque mode: the host's end. Pure.

The object dictionary, the PDO mappings and their encoding come from the node's EDS through the
``canopen`` library (``drivers/dc_load.eds`` for the emulated load); nothing of canopen that
runs a thread (its Network's notifier, SYNC producer, periodic PDOs) is used here. Per host
tick k (:class:`Cia402Link`, called by :class:`Cia402Drivers` inside the host tick)::

    link.receive(msg, k)        # TPDO1, EMCY, heartbeat of the node -> Verdict
    link.transmit(k, tl, enable, quick_stop)  # RPDO1 (controlword, target torque), SYNC, heartbeat

What replaces the bench protocol's tick echo (docs/design/cia402.md): a synchronous TPDO answers
the SYNC before it, so a TPDO drained at tick k answers the SYNC sent at k-1; one TPDO is taken
per SYNC sent, in order (a node that stalled answers the SYNCs it queued one by one), and none
before the first. The SYNC carries the CiA 301 counter (1..240) so
the node, and a bus recording, can tell which tick each SYNC was.

Bring-up (NMT, SDO configuration) is :mod:`enps_drivers.cia402_bringup`, before the first tick.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import can

from enps_drivers.codec import EncodeError, FrameCodec
from enps_drivers.dbc import Protocol
from enps_drivers.receiver import Verdict

# The link's frames: the node's own COB-IDs from its EDS (Cia402Config.cob_ids), the host's
# SYNC and NMT from the mapping's DBC (CiA 301's default SYNC ID is HOST_CMD's: the DBC's SYNC
# is written into the node's 0x1005 at bring-up), the heartbeats as CiA 301 fixes them.
CANOPEN_FRAMES = {"NMT": ("Command", "NodeId"), "SYNC": ("Counter",)}   # and their signals
NMT_COMMANDS = ("START", "STOP", "ENTER_PRE_OPERATIONAL", "RESET_NODE", "RESET_COMMUNICATION")
NMT_ERROR_CONTROL = 0b1110       # CiA 301 function code of the heartbeat: COB-ID = code << 7 | node
COB_ID_11_BITS = 0x7FF           # a COB-ID object's CAN ID; bits 29-31 are flags (CiA 301)
COB_ID_29_BIT_FRAME = 1 << 29
SYNC_OVERFLOW = 240              # 0x1019: the SYNC counter runs 1..240
HOST_NODE_ID = 127               # the host's node ID as NMT master, for its own heartbeat
HEARTBEAT_MS = 100               # 0x1017 of the node, and the host's own period
CONSUMER_FACTOR = 2.5            # a heartbeat older than 2.5 periods is lost (0x1016)
HOST_HEARTBEATS_PER_PERIOD = 4   # the host's heartbeat comes 4 times per period
CST_MODE = 10                    # 0x6060 modes of operation: cyclic synchronous torque
VELOCITY_UNIT_RPM = 0.01         # this node's unit of 0x606C (docs/design/cia402.md)
RPM = 2 * math.pi / 60
# NMT states as a heartbeat carries them (CiA 301)
BOOT_UP, STOPPED, OPERATIONAL, PRE_OPERATIONAL = 0x00, 0x04, 0x05, 0x7F
NMT_NAMES = {BOOT_UP: "boot-up", STOPPED: "stopped", OPERATIONAL: "operational",
             PRE_OPERATIONAL: "pre-operational"}


class State(enum.Enum):
    """The CiA 402 drive states (IEC 61800-7-201, the power drive system state machine)."""
    NOT_READY_TO_SWITCH_ON = "not ready to switch on"
    SWITCH_ON_DISABLED = "switch on disabled"
    READY_TO_SWITCH_ON = "ready to switch on"
    SWITCHED_ON = "switched on"
    OPERATION_ENABLED = "operation enabled"
    QUICK_STOP_ACTIVE = "quick stop active"
    FAULT_REACTION_ACTIVE = "fault reaction active"
    FAULT = "fault"


S = State
# statusword (0x6041) bits 0-3, 5, 6 of each state: (mask, value), the standard's table
STATUSWORD = {
    S.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00), S.SWITCH_ON_DISABLED: (0x4F, 0x40),
    S.READY_TO_SWITCH_ON: (0x6F, 0x21), S.SWITCHED_ON: (0x6F, 0x23),
    S.OPERATION_ENABLED: (0x6F, 0x27), S.QUICK_STOP_ACTIVE: (0x6F, 0x07),
    S.FAULT_REACTION_ACTIVE: (0x4F, 0x0F), S.FAULT: (0x4F, 0x08),
}
# controlword (0x6040) commands, bits 0-3 and 7 (bit 7 rising: fault reset)
SHUTDOWN, SWITCH_ON, ENABLE_OPERATION = 0x06, 0x07, 0x0F
DISABLE_VOLTAGE, QUICK_STOP, DISABLE_OPERATION, FAULT_RESET = 0x00, 0x02, 0x07, 0x80
# what the host supervisor reads, in the bench protocol's state names (drivers/bench.dbc)
BENCH_STATE = {S.NOT_READY_TO_SWITCH_ON: "INIT", S.SWITCH_ON_DISABLED: "READY",
               S.READY_TO_SWITCH_ON: "READY", S.SWITCHED_ON: "READY",
               S.OPERATION_ENABLED: "RUNNING", S.QUICK_STOP_ACTIVE: "ESTOP",
               S.FAULT_REACTION_ACTIVE: "FAULT", S.FAULT: "FAULT"}


def state_of(statusword: int) -> State | None:
    """The drive state a statusword reports (None: a bit pattern of no state)."""
    for state, (mask, value) in STATUSWORD.items():
        if statusword & mask == value:
            return state
    return None


def statusword_of(state: State) -> int:
    """The statusword a node in ``state`` reports (bit 9, remote: the controlword is obeyed;
    bit 4, voltage enabled, in the states with power on)."""
    voltage = 0x10 if state in (S.SWITCHED_ON, S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE) else 0
    return STATUSWORD[state][1] | voltage | 0x200


def command_of(controlword: int) -> str | None:
    """The device control command of a controlword's bits 0-3 (bit 7 clear), as the standard's
    command table names it; None: bit 7 set (fault reset) or no command."""
    if controlword & 0x80:
        return None
    low = controlword & 0x0F
    if not low & 0x02:
        return "disable voltage"
    if not low & 0x04:
        return "quick stop"
    if low & 0x07 == 0x06:
        return "shutdown"
    return "enable operation" if low & 0x08 else "switch on"


def transition(state: State, controlword: int, previous: int, fault: bool = False) -> State:
    """The node's state after one controlword (the drive's side of the state machine): the
    transitions 1-16 of the standard. ``fault``: a fault is present (transition 13, and no
    fault reset while it lasts)."""
    if fault and state not in (S.FAULT_REACTION_ACTIVE, S.FAULT):
        return S.FAULT_REACTION_ACTIVE                                   # 13
    if state is S.FAULT_REACTION_ACTIVE:
        return S.FAULT                                                   # 14
    if state is S.FAULT:
        rising = controlword & 0x80 and not previous & 0x80
        return S.SWITCH_ON_DISABLED if rising and not fault else S.FAULT  # 15
    if state is S.NOT_READY_TO_SWITCH_ON:
        return S.SWITCH_ON_DISABLED                                      # 1
    cmd = command_of(controlword)
    if cmd is None:
        return state
    if state is S.SWITCH_ON_DISABLED:
        return S.READY_TO_SWITCH_ON if cmd == "shutdown" else state      # 2
    if state is S.READY_TO_SWITCH_ON:
        return {"switch on": S.SWITCHED_ON, "enable operation": S.SWITCHED_ON,     # 3
                "disable voltage": S.SWITCH_ON_DISABLED,                          # 7
                "quick stop": S.SWITCH_ON_DISABLED}.get(cmd, state)               # 7
    if state is S.SWITCHED_ON:
        return {"enable operation": S.OPERATION_ENABLED,                 # 4
                "shutdown": S.READY_TO_SWITCH_ON,                        # 6
                "disable voltage": S.SWITCH_ON_DISABLED,                 # 10
                "quick stop": S.SWITCH_ON_DISABLED}.get(cmd, state)      # 10
    if state is S.OPERATION_ENABLED:
        return {"switch on": S.SWITCHED_ON,                              # 5 (disable operation)
                "shutdown": S.READY_TO_SWITCH_ON,                        # 8
                "disable voltage": S.SWITCH_ON_DISABLED,                 # 9
                "quick stop": S.QUICK_STOP_ACTIVE}.get(cmd, state)       # 11
    # quick stop active
    return {"disable voltage": S.SWITCH_ON_DISABLED,                     # 12
            "enable operation": S.OPERATION_ENABLED}.get(cmd, state)     # 16


def controlword_for(state: State | None, enable: bool, previous: int) -> int:
    """The host's next controlword: one transition per SYNC towards operation enabled
    (``enable``) or ready to switch on, and out of a fault by a fault reset only when the host
    does not ask for torque (as the bench protocol leaves FAULT only through a disabled
    command). ``state`` None: the node has not reported yet."""
    if state is S.FAULT:
        return DISABLE_VOLTAGE if enable or previous & FAULT_RESET else FAULT_RESET
    if state in (S.FAULT_REACTION_ACTIVE, S.QUICK_STOP_ACTIVE):
        return DISABLE_VOLTAGE
    if state is S.READY_TO_SWITCH_ON:
        return SWITCH_ON if enable else SHUTDOWN
    if state is S.SWITCHED_ON:
        return ENABLE_OPERATION if enable else SHUTDOWN
    if state is S.OPERATION_ENABLED:
        return ENABLE_OPERATION if enable else DISABLE_OPERATION
    return SHUTDOWN


# -- the node's description ----------------------------------------------------------------------
@dataclass(frozen=True)
class Cia402Config:
    """A mapping's ``load: cia402: {eds: FILE, node: N}``: the node and what its EDS says."""
    eds: Path
    node: int
    heartbeat_ms: int = HEARTBEAT_MS
    eds_text: str = field(default="", repr=False)  # read once: a manifest's copy does not stay
    rated_torque: float = field(default=0.0)    # N·m, 0x6076 (mN·m in the EDS)
    max_torque: int = field(default=1000)       # per mille of rated, 0x6072
    protocol: Protocol | None = field(default=None, repr=False, compare=False)  # SYNC, NMT

    @cached_property
    def cob_ids(self) -> Mapping[str, int]:
        """The link's frames by name: the node's own COB-IDs from its EDS (canopen resolves
        $NODEID), its SDO channel as canopen's client speaks it, SYNC and NMT from the DBC, the
        heartbeats as CiA 301 fixes them."""
        import canopen
        od = self.object_dictionary()
        sdo = canopen.RemoteNode(self.node, od).sdo
        frame = self.protocol.frame
        return MappingProxyType({
            "EMCY": _can_id(od[0x1014]), "TPDO1": _can_id(od[0x1800][1]),
            "RPDO1": _can_id(od[0x1400][1]), "SDO_TX": sdo.tx_cobid, "SDO_RX": sdo.rx_cobid,
            "HEARTBEAT": NMT_ERROR_CONTROL << 7 | self.node,
            "SYNC": frame("SYNC").frame_id, "NMT": frame("NMT").frame_id,
            "HOST_HEARTBEAT": NMT_ERROR_CONTROL << 7 | HOST_NODE_ID})

    def nmt_command(self, name: str) -> int:
        """The NMT command specifier of ``name`` (START, ENTER_PRE_OPERATIONAL...): the DBC's."""
        choices = self.protocol.frame("NMT").signal("Command").choices
        return next(code for code, text in choices.items() if text == name)

    def object_dictionary(self):
        """A fresh object dictionary of the node, from the EDS text."""
        import io
        from canopen.objectdictionary.eds import import_eds
        return import_eds(io.StringIO(self.eds_text), self.node)

    def heartbeat_ticks(self, dt: float) -> int:
        return max(1, round(self.heartbeat_ms / 1000 / dt))

    def consumer_ticks(self, dt: float) -> int:
        return math.ceil(CONSUMER_FACTOR * self.heartbeat_ticks(dt))

    def host_heartbeat_ticks(self, dt: float) -> int:
        """The host's own heartbeat, 4 times a period: counted in ticks it executes, it must
        not look dead to the node's wall clock when the host falls behind for a while."""
        return max(1, round(self.heartbeat_ms / HOST_HEARTBEATS_PER_PERIOD / 1000 / dt))


def _can_id(var) -> int:
    """The CAN ID of a COB-ID object of the EDS: bit 31 (not valid) and bit 30 (no RTR) are
    flags the bring-up sets; bit 29, a 29-bit ID, the link does not speak."""
    if var.default & COB_ID_29_BIT_FRAME:
        raise ValueError(f"0x{var.index:04X} {var.name}: a 29-bit CAN ID (the link speaks "
                         "11-bit ones)")
    return var.default & COB_ID_11_BITS


def cyclic_frames(config: Cia402Config, dt: float) -> tuple[tuple[str, int, int], ...]:
    """(name, DLC, period in ticks) of what the CiA 402 link puts on the bus in a run: RPDO1,
    SYNC and TPDO1 every tick, both heartbeats (DLCs of the PDOs from the EDS's maps, of the
    SYNC from the DBC)."""
    od = config.object_dictionary()

    def dlc(mapping_index: int) -> int:
        record = od[mapping_index]
        return sum(record[i].default & 0xFF for i in range(1, record[0].default + 1)) // 8
    return (("RPDO1", dlc(0x1600), 1), ("SYNC", config.protocol.frame("SYNC").dlc, 1),
            ("TPDO1", dlc(0x1A00), 1), ("HEARTBEAT", 1, config.heartbeat_ticks(dt)),
            ("HOST_HEARTBEAT", 1, config.host_heartbeat_ticks(dt)))


def load_cia402(mapping_path: Path, data, eds_path: str | Path | None = None,
                protocol: Protocol | None = None) -> Cia402Config:
    """``cia402: {eds, node, heartbeat_ms}`` of a mapping file; errors name file and key.
    ``eds_path``: where the EDS is when not where the ``eds`` key says (a run's manifest);
    ``protocol``: the mapping's DBC (the bench DBC by default), which has the host's SYNC and
    NMT and must have no frame on the node's COB-IDs."""
    from enps_drivers.dbc import load_protocol
    from enps_drivers.errors import ConfigError
    key = "load.cia402"
    if not isinstance(data, Mapping):
        raise ConfigError(mapping_path, key, "expected {eds: FILE, node: N}")
    unknown = set(data) - {"eds", "node", "heartbeat_ms"}
    if unknown:
        raise ConfigError(mapping_path, f"{key}.{sorted(unknown)[0]}",
                          "unknown key (expected eds, node, heartbeat_ms)")
    node = data.get("node")
    if not isinstance(node, int) or isinstance(node, bool) or not 1 <= node <= 127:
        raise ConfigError(mapping_path, f"{key}.node", f"expected a node ID 1..127, got {node!r}")
    hb = data.get("heartbeat_ms", HEARTBEAT_MS)
    if not isinstance(hb, int) or isinstance(hb, bool) or not 1 <= hb <= 65535:
        raise ConfigError(mapping_path, f"{key}.heartbeat_ms", f"expected 1..65535 ms, got {hb!r}")
    if "eds" not in data:
        raise ConfigError(mapping_path, f"{key}.eds", "missing")
    eds = Path(eds_path) if eds_path is not None \
        else (Path(mapping_path).parent / str(data["eds"])).resolve()
    if not eds.is_file():
        raise ConfigError(mapping_path, f"{key}.eds", f"no such file: {eds}")
    protocol = protocol if protocol is not None else load_protocol()
    for name, signals in CANOPEN_FRAMES.items():
        if not protocol.has(name):
            raise ConfigError(mapping_path, "dbc", f"{protocol.path.name} has no frame {name}, "
                                                   "which a CiA 402 load needs")
        if tuple(s.name for s in protocol.frame(name).signals) != signals:
            raise ConfigError(mapping_path, "dbc", f"{protocol.path.name}: {name} must have the "
                                                   f"signals {', '.join(signals)} (CiA 301)")
    missing = set(NMT_COMMANDS) - set(protocol.frame("NMT").signal("Command").choices.values())
    if missing:
        raise ConfigError(mapping_path, "dbc", f"{protocol.path.name}: NMT.Command has no value "
                                               f"{', '.join(sorted(missing))}")
    cfg = Cia402Config(eds=eds, node=node, heartbeat_ms=hb, protocol=protocol,
                       eds_text=eds.read_text(encoding="latin-1"))
    try:
        od = cfg.object_dictionary()
        rated = od[0x6076].default / 1000.0
        max_torque = od[0x6072].default
        for index in (0x1400, 0x1600, 0x1800, 0x1A00, 0x6040, 0x6041, 0x606C, 0x6071, 0x6077):
            od[index]
        ids = cfg.cob_ids
    except ImportError:
        raise ConfigError(mapping_path, key, "needs the canopen package "
                                              "(pip install 'enps-hil[canopen]')") from None
    except (KeyError, ValueError, TypeError, AttributeError) as exc:
        raise ConfigError(eds, None, f"not a CiA 402 CST node's EDS: {exc}") from None
    for name, frame_id in ids.items():
        taken = protocol.by_id(frame_id)
        if taken is not None and taken.name != name:
            raise ConfigError(mapping_path, f"{key}.node", f"node {node}'s {name} 0x{frame_id:03X}"
                                                           f" is {taken.name} of "
                                                           f"{protocol.path.name}")
    return replace(cfg, rated_torque=rated, max_torque=int(max_torque))


class PdoCodec:
    """RPDO1 and TPDO1 as the EDS maps them. canopen reads the maps (on a network that is never
    connected: nothing is sent or received through it); each map is compiled once into one
    ``struct`` layout from canopen's offsets and data types, since canopen's per-variable access
    costs tens of µs, too much for the tick. ``*_canopen`` encode and decode by canopen itself:
    the reference the compiled layouts are tested against (tests/cia402/test_cia402_link.py)."""

    def __init__(self, config: Cia402Config):
        import canopen
        self.network = canopen.Network()
        self.remote = canopen.RemoteNode(config.node, config.object_dictionary())
        self.network.add_node(self.remote)
        self.remote.tpdo.read(from_od=True)
        self.remote.rpdo.read(from_od=True)
        self.tpdo, self.rpdo = self.remote.tpdo[1], self.remote.rpdo[1]
        self.tpdo_dlc, self.rpdo_dlc = len(self.tpdo.data), len(self.rpdo.data)
        self._tpdo, self._tpdo_order = _layout(self.tpdo, (0x6041, 0x606C, 0x6077))
        self._rpdo, self._rpdo_order = _layout(self.rpdo, (0x6040, 0x6071))

    def rpdo_payload(self, controlword: int, target_torque: int) -> bytes:
        return self._rpdo.pack(*_ordered(self._rpdo_order, (controlword, target_torque)))

    def rpdo_values(self, data: bytes) -> tuple[int, int]:
        return _ordered(self._rpdo_order, self._rpdo.unpack(data), back=True)

    def tpdo_payload(self, statusword: int, velocity: int, torque: int) -> bytes:
        return self._tpdo.pack(*_ordered(self._tpdo_order, (statusword, velocity, torque)))

    def tpdo_values(self, data: bytes) -> tuple[int, int, int]:
        """(statusword, velocity actual, torque actual) of a TPDO1 payload."""
        return _ordered(self._tpdo_order, self._tpdo.unpack(data), back=True)

    # -- the reference: canopen's own PDO variables ------------------------------------------
    def tpdo_payload_canopen(self, statusword: int, velocity: int, torque: int) -> bytes:
        v = {var.index: var for var in self.tpdo.map}
        v[0x6041].raw, v[0x606C].raw, v[0x6077].raw = statusword, velocity, torque
        return bytes(self.tpdo.data)

    def tpdo_values_canopen(self, data: bytes) -> tuple[int, int, int]:
        self.tpdo.data = bytearray(data)
        v = {var.index: var for var in self.tpdo.map}
        return v[0x6041].raw, v[0x606C].raw, v[0x6077].raw

    def rpdo_payload_canopen(self, controlword: int, target_torque: int) -> bytes:
        v = {var.index: var for var in self.rpdo.map}
        v[0x6040].raw, v[0x6071].raw = controlword, target_torque
        return bytes(self.rpdo.data)


def _layout(pdo, objects: tuple[int, ...]):
    """One little-endian struct for a PDO map of whole-byte variables, and where each of
    ``objects`` sits in it; a map it cannot compile is refused (the EDS's, named)."""
    import struct as _struct
    fields, order, at = [], [], 0
    for var in pdo.map:
        if var.offset != at or var.length % 8:
            raise ValueError(f"{pdo.name}: 0x{var.index:04X} is not byte-aligned")
        fmt = var.od.STRUCT_TYPES[var.od.data_type].format.lstrip("<")
        fields.append(fmt)
        order.append(var.index)
        at += var.length
    missing = [f"0x{i:04X}" for i in objects if i not in order]
    if missing or len(order) != len(objects):
        raise ValueError(f"{pdo.name} maps {', '.join(f'0x{i:04X}' for i in order)}, expected "
                         f"{', '.join(f'0x{i:04X}' for i in objects)}")
    return _struct.Struct("<" + "".join(fields)), tuple(order.index(i) for i in objects)


def _ordered(order: tuple[int, ...], values, back: bool = False) -> tuple:
    """``values`` from the caller's order into the map's (``back``: the map's into the caller's)."""
    if back:
        return tuple(values[i] for i in order)
    out = [0] * len(order)
    for value, i in zip(values, order):
        out[i] = value
    return tuple(out)


def _message(can_id: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False, dlc=len(data),
                       check=False)


class Cia402Link:
    """What the host knows of the CiA 402 load, with the interface of the bench protocol's
    controller record (``si``, ``age``, ``answered_tick``, ``main``, ``main_tick``), so the host
    tick reads it alike. ``receiver`` (the bench link's) gets the counts of every class."""

    def __init__(self, config: Cia402Config, dt: float, receiver, timeout_ticks: int,
                 torque_bound: float = math.inf, speed_step: float = math.inf):
        self.config = config
        self.codec = PdoCodec(config)
        ids = config.cob_ids
        self.ids = {ids["TPDO1"]: "TPDO1", ids["EMCY"]: "EMCY", ids["HEARTBEAT"]: "HEARTBEAT",
                    ids["SDO_TX"]: "SDO_TX"}
        self.frames = ("TPDO1", "EMCY", "HEARTBEAT")
        self.main = "TPDO1"
        self.receiver = receiver
        self.timeout = {"TPDO1": timeout_ticks}
        self.hb_period = config.host_heartbeat_ticks(dt)
        self.hb_timeout = config.consumer_ticks(dt)
        self.torque_unit = config.rated_torque / 1000.0     # N·m per unit of 0x6071/0x6077
        self.torque_bound = torque_bound + self.torque_unit / 2
        self.speed_step = speed_step
        self.si: dict = {}
        self.ticks: dict[str, int] = {}
        self.main_tick: int | None = None
        self.answered_tick: int | None = None
        self.state: State | None = None
        self.nmt: int | None = None
        self.emcy: int = 0                   # the error code of an active EMCY (0: none)
        self.emcy_text = ""
        self._sync_tick: int | None = None   # the last SYNC sent
        # SYNCs sent that no good TPDO has answered yet, the oldest first in line; at most the
        # link timeout + 1 of them, as the bench protocol's echo window (an older answer
        # would have lost the link anyway)
        self._unanswered = 0
        self._window = timeout_ticks + 1
        self._speed_tick: int | None = None
        self.controlword = 0
        self._rpdo_id, self._hb_id, self._sync_id = ids["RPDO1"], ids["HOST_HEARTBEAT"], ids["SYNC"]
        self._sync_payload = FrameCodec(config.protocol.frame("SYNC")).packer(("Counter",))

    # -- receive -----------------------------------------------------------------------------
    def owns(self, msg) -> bool:
        return not (msg.is_error_frame or msg.is_remote_frame or msg.is_fd or msg.is_extended_id) \
            and msg.arbitration_id in self.ids

    def receive(self, msg, tick: int) -> Verdict:
        name = self.ids[msg.arbitration_id]
        data = bytes(msg.data)
        verdict = getattr(self, "_" + name.lower())(data, tick)
        counts = self.receiver.counts
        counts[verdict] += 1
        self.receiver.frame_counts.setdefault(name, type(counts)())[verdict] += 1
        if verdict is Verdict.GOOD:
            self.ticks[name] = tick
        else:
            self.receiver.last_rejected[name] = (verdict, tick)
        return verdict

    def _tpdo1(self, data: bytes, tick: int) -> Verdict:
        if len(data) != self.codec.tpdo_dlc:
            return Verdict.WRONG_DLC
        status, velocity, torque = self.codec.tpdo_values(data)
        state = state_of(status)
        if state is None:
            return Verdict.OUT_OF_RANGE
        if not self._unanswered:              # no SYNC it can answer: not from the node
            return Verdict.IMPLAUSIBLE_ECHO
        speed = velocity * VELOCITY_UNIT_RPM * RPM
        torque_nm = torque * self.torque_unit
        if abs(torque_nm) > self.torque_bound:
            return Verdict.IMPLAUSIBLE_VALUE
        answered = self._sync_tick - self._unanswered + 1     # the oldest SYNC not answered
        last = self.si.get("speed")
        if last is not None:
            n = answered - self._speed_tick
            if abs(speed - last) > self.speed_step * (n + 1) + VELOCITY_UNIT_RPM * RPM:
                return Verdict.IMPLAUSIBLE_VALUE
        self._unanswered -= 1
        self._speed_tick = answered
        self.state = state
        self.main_tick = tick
        self.answered_tick = answered
        self.si.update(speed=speed, torque=torque_nm, statusword=status)
        self._health()
        return Verdict.GOOD

    def _emcy(self, data: bytes, tick: int) -> Verdict:
        if len(data) != 8:
            return Verdict.WRONG_DLC
        code, register = struct.unpack_from("<HB", data)
        self.emcy = code
        self.emcy_text = f"EMCY 0x{code:04X} (error register 0x{register:02X}) at tick {tick}" \
            if code else ""
        self._health()
        return Verdict.GOOD

    def _heartbeat(self, data: bytes, tick: int) -> Verdict:
        if len(data) != 1:
            return Verdict.WRONG_DLC
        if data[0] & 0x7F not in NMT_NAMES:
            return Verdict.OUT_OF_RANGE
        self.nmt = data[0] & 0x7F
        self._health()
        return Verdict.GOOD

    def _sdo_tx(self, data: bytes, tick: int) -> Verdict:
        return Verdict.NOT_CONSUMED          # the host asks nothing by SDO during a run

    def _health(self) -> None:
        """The state the supervisor reads: the statusword's, FAULT while an EMCY is active or
        the node has left operational."""
        state = BENCH_STATE[self.state] if self.state is not None else None
        if self.emcy or (self.nmt is not None and self.nmt != OPERATIONAL):
            state = "FAULT"
        if state is not None:
            self.si["state"] = state

    # -- freshness ---------------------------------------------------------------------------
    def age(self, tick: int) -> int | None:
        """Ticks since the last good TPDO1, or since the last heartbeat when that is older
        than the consumer time (a node whose heartbeat stopped is lost)."""
        if self.main_tick is None:
            return None
        hb = self.ticks.get("HEARTBEAT")
        hb_age = tick - (hb if hb is not None else self.hb_start)
        if hb_age > self.hb_timeout:
            return hb_age
        return tick - self.main_tick

    hb_start = 0

    def why_lost(self, tick: int, reason: str) -> str:
        hb = self.ticks.get("HEARTBEAT")
        hb_age = tick - (hb if hb is not None else self.hb_start)
        if hb_age > self.hb_timeout:
            return (f"load controller lost: no heartbeat from CANopen node {self.config.node} "
                    f"for {hb_age} ticks (consumer time {self.hb_timeout} ticks)")
        rejected = self.receiver.last_rejected.get("TPDO1")
        text = f"load controller lost: no good TPDO1 for {tick - self.main_tick} ticks" \
            if self.main_tick is not None else reason
        if rejected is None or (self.main_tick is not None and rejected[1] <= self.main_tick):
            return f"{text}, none arrived since"
        return f"{text}, frames arrived but were dropped (the last at tick {rejected[1]}: " \
               f"{rejected[0].value})"

    def fault_text(self) -> str:
        if self.emcy:
            return f"load controller reports a fault: {self.emcy_text}"
        if self.nmt is not None and self.nmt != OPERATIONAL:
            return f"load controller reports a fault: CANopen node {self.config.node} is " \
                   f"{NMT_NAMES[self.nmt]}"
        return f"load controller reports a fault: CiA 402 state {self.state.value}" \
            if self.state is not None else ""

    def snapshot(self, cls, tick: int):
        from enps_drivers.host import Link
        age = self.age(tick)
        ages = {f: (tick - self.ticks[f]) if f in self.ticks else None for f in self.frames}
        link = Link.NEVER_SEEN if age is None else \
            Link.LOST if age > self.timeout["TPDO1"] else Link.OK
        keep = {k: v for k, v in self.si.items() if k in ("torque", "state")}
        return cls(link=link, age=age, ages=MappingProxyType(ages),
                   answered_tick=self.answered_tick, **keep)

    # -- transmit ----------------------------------------------------------------------------
    def target_torque(self, tl: float) -> int:
        """0x6071 for ``tl`` N·m, per mille of the rated torque.

        :raises EncodeError: NaN, or beyond 0x6072 (never sent)
        """
        if not math.isfinite(tl):
            raise EncodeError(self._rpdo_id, f"RPDO1 target torque (0x6071): not finite ({tl})")
        raw = round(tl / self.torque_unit)
        if abs(raw) > self.config.max_torque:
            raise EncodeError(self._rpdo_id, f"RPDO1 target torque (0x6071): {tl:.3f} N·m beyond the node's max "
                              f"torque 0x6072 = {self.config.max_torque} ‰ of "
                              f"{self.config.rated_torque:g} N·m")
        return raw

    def transmit(self, tick: int, tl: float, enable: bool, quick_stop: bool) -> list[can.Message]:
        """This tick's RPDO1 (its controlword, the target torque), SYNC with its counter and, every
        heartbeat period, the host's heartbeat."""
        cw = QUICK_STOP if quick_stop else controlword_for(self.state, enable, self.controlword)
        torque = self.target_torque(tl) if cw == ENABLE_OPERATION else 0
        self.controlword = cw
        out = [_message(self._rpdo_id, self.codec.rpdo_payload(cw, torque)),
               _message(self._sync_id, self._sync_payload(tick % SYNC_OVERFLOW + 1))]
        self._sync_tick = tick
        self._unanswered = min(self._unanswered + 1, self._window)
        if tick % self.hb_period == 0:
            out.append(_message(self._hb_id, bytes((OPERATIONAL,))))
        return out


class Cia402Drivers:
    """The host's drivers with the DC load on CiA 402: the drive stays on the bench protocol
    (:class:`enps_drivers.host.HostDrivers` with the mapping's drive section), the load is a
    :class:`Cia402Link`. The host tick calls it as it calls ``HostDrivers``; ``link_frames``
    gives the CANopen frames after the bench protocol's. Every frame received counts for the
    host receipt, whatever its protocol."""

    def __init__(self, mapping, config: Cia402Config, dt: float, timeout_ticks: int,
                 answers_only: bool = True, plausibility: tuple = ()):
        from enps_drivers.host import HostDrivers
        from enps_drivers.plausibility import Bound, Proportional, Step
        drive_rules = tuple(r for r in plausibility if r.value.startswith("drive."))
        self.bench = HostDrivers(replace(mapping, load=()), timeout_ticks=timeout_ticks,
                                 answers_only=answers_only, plausibility=drive_rules)
        # the load's torque is bounded as the bench's LOAD_FB is (kΦ × the current bound),
        # its velocity steps as the shaft's (the same shaft)
        bound = next((r.limit for r in plausibility if isinstance(r, Bound)
                      and r.value == "load.i_a"), None)
        gain = next((r for r in plausibility if isinstance(r, Proportional)
                     and r.value == "load.torque"), None)
        step = next((r.per_tick for r in plausibility if isinstance(r, Step)
                     and r.value == "drive.speed"), math.inf)
        torque_bound = abs(gain.gain) * bound + gain.tol if bound and gain else math.inf
        self.link = Cia402Link(config, dt, self.bench.receiver, timeout_ticks,
                               torque_bound=torque_bound, speed_step=step)
        self.config = config
        self.mapping, self.codec, self.receiver = mapping, self.bench.codec, self.bench.receiver
        self.drive, self.load = self.bench.drive, self.link
        self._tl, self._enable, self._quick_stop = 0.0, False, False

    @property
    def receive_ids(self) -> list[int]:
        """The IDs the host receives: the drive's feedback and the node's CANopen frames."""
        return [self.codec[f].frame_id for f in self.drive.frames] + list(self.link.ids)

    def receive(self, msg, tick: int) -> Verdict:
        if self.link.owns(msg):
            self.bench.drained += 1
            self.bench.last_drained = msg
            return self.link.receive(msg, tick)
        return self.bench.receive(msg, tick)

    def command(self, tick: int, speed_ref: float, tl: float, drive_enable: bool,
                load_enable: bool, ftc_enable: bool) -> can.Message:
        """HOST_CMD for the drive (its load fields zero: the load is not on it); ``tl`` and
        ``load_enable`` go out in this tick's RPDO1 (:meth:`link_frames`).

        :raises EncodeError: a value neither protocol can carry (nothing is sent)
        """
        if load_enable:
            self.link.target_torque(tl)
        msg = self.bench.command(tick, speed_ref, 0.0, drive_enable, False, ftc_enable)
        self._tl, self._enable = tl, load_enable
        return msg

    def commands(self, tick: int, speed_ref: float, tl: float, drive_enable: bool,
                 load_enable: bool, ftc_enable: bool) -> list[can.Message]:
        return [self.command(tick, speed_ref, tl, drive_enable, load_enable, ftc_enable)]

    def estop(self, reason: str | int = "UNSPECIFIED") -> can.Message:
        """ESTOP for the drive; the load gets a quick stop in this tick's RPDO1."""
        self._quick_stop = True
        return self.bench.estop(reason)

    def estops(self, reason: str | int = "UNSPECIFIED") -> list[can.Message]:
        self._quick_stop = True
        return self.bench.estops(reason)

    def receipt(self, tick: int):
        return self.bench.receipt(tick)

    def note_sent(self, tick: int) -> None:
        self.bench.note_sent(tick)

    def link_frames(self, tick: int) -> list[can.Message]:
        quick, self._quick_stop = self._quick_stop, False
        return self.link.transmit(tick, self._tl, self._enable, quick)

    def feedback(self, tick: int):
        from enps_drivers.host import Feedback, LoadFeedback
        fb = self.bench.feedback(tick)
        return Feedback(drive=fb.drive, load=self.link.snapshot(LoadFeedback, tick),
                        counts=fb.counts)
