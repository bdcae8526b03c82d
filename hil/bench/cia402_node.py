"""The emulator's DC load as a CiA 402 node (cyclic synchronous torque), from the same EDS as the
host's (docs/design/cia402.md).

:class:`Cia402Node` is canopen's ``LocalNode`` on that EDS (its object dictionary, its SDO server
for the host's bring-up configuration, its NMT state) driven frame by frame, with no thread: the
network it is associated with only collects what it sends. The node's own cyclic behaviour is
here: the CiA 402 state machine (enps_drivers.cia402.transition), RPDO1 applied and TPDO1 sent at each
SYNC, an EMCY on a fault, its heartbeat every 0x1017 ms of its own ticks, and the host's
heartbeat watched against 0x1016.

:class:`Cia402Emulator` is the bench emulator with this node for its load: the drive still
answers HOST_CMD on the bench protocol, LOAD_FB is never sent, and the bench model steps at the
SYNC, with the load's torque and enable from the node, the drive's from the HOST_CMD of the tick.
"""

from __future__ import annotations

import struct

import can

from enps_drivers.cia402 import (BOOT_UP, CANOPEN_FRAMES, COB_ID_11_BITS, CST_MODE, OPERATIONAL,
                            PRE_OPERATIONAL, RPM, STOPPED, VELOCITY_UNIT_RPM, Cia402Config,
                            PdoCodec, State, statusword_of, transition)
from enps_drivers.codec import FrameCodec
from hil.bench.emulator import Emulator
from hil.bench.model import BenchCommand

# CiA 301 / CiA 402 emergency error codes the node sends
EMCY_HEARTBEAT = 0x8130          # life guard or heartbeat error (the host's heartbeat stopped)
EMCY_SYNC_LOST = 0x8700          # sync controller error (CiA 301: SYNC missing or counter gap)
EMCY_GENERIC = 0x1000            # generic error (a fault injected by a test or a harness)


class _Collector:
    """The network a LocalNode sends through: keeps the frames, runs nothing."""

    def __init__(self):
        self.sent: list[can.Message] = []
        self.heartbeat_ms = 0

    def send_message(self, can_id, data, remote=False):
        self.sent.append(can.Message(arbitration_id=can_id, data=bytes(data),
                                     is_extended_id=False, check=False))

    def send_periodic(self, can_id, data, period, remote=False):
        self.heartbeat_ms = round(period * 1000)    # the node's heartbeat: sent by tick instead
        return _NoTask()

    def subscribe(self, *args):
        pass

    def unsubscribe(self, *args):
        pass


class _NoTask:
    def stop(self):
        pass

    def update(self, data):
        pass


class Cia402Node:
    def __init__(self, config: Cia402Config, dt: float):
        import canopen
        self.config, self.dt = config, dt
        self.local = canopen.LocalNode(config.node, config.object_dictionary())
        self.net = _Collector()
        for part in (self.local, self.local.sdo, self.local.nmt, self.local.tpdo,
                     self.local.rpdo, self.local.emcy):
            part.network = self.net
        self.pdo = PdoCodec(config)
        self.ids = config.cob_ids
        self._nmt_frame = FrameCodec(config.protocol.frame("NMT"))
        self._nmt_names = self._nmt_frame.spec.signal("Command").choices
        self.state = State.NOT_READY_TO_SWITCH_ON
        self.controlword = self._previous = 0
        self.target = 0                  # 0x6071 as received
        self.fault_code = 0              # the error code of an active fault (0: none)
        self.cause = False               # its cause is still there (no fault reset clears it)
        self.sync_counter: int | None = None
        self.syncs = self.sync_gaps = 0
        self.host_heartbeat: int | None = None    # tick of the host's last heartbeat
        self._next_heartbeat = 0
        self.log: list[tuple[int, str]] = []
        self.local.nmt._state = PRE_OPERATIONAL   # after its boot-up
        self.local.add_read_callback(self._on_read)
        self._settings()

    # -- object dictionary ---------------------------------------------------------------------
    def read(self, index: int, sub: int = 0) -> int:
        """An object's value as the node holds it (the host's SDO writes included)."""
        od = self.local.object_dictionary[index]
        var = od if sub == 0 and not hasattr(od, "subindices") else od[sub]
        return var.decode_raw(self.local.get_data(index, sub))

    def _settings(self) -> None:
        """What the node uses every frame, read again after each SDO request."""
        self.sync_id = self.read(0x1005) & COB_ID_11_BITS
        self.sync_overflow = self.read(0x1019)
        self.heartbeat_ms = self.read(0x1017)
        self.consumer_ms = self.read(0x1016, 1) & 0xFFFF

    def _on_read(self, index, subindex, od):
        """The objects the drive computes (canopen asks before its data store)."""
        if index == 0x6041:
            return statusword_of(self.state)
        if index == 0x6061:
            return self.read(0x6060)
        if index == 0x603F:
            return self.fault_code
        return None

    @property
    def nmt(self) -> int:
        return self.local.nmt._state

    @property
    def operational(self) -> bool:
        return self.nmt == OPERATIONAL

    @property
    def torque_enabled(self) -> bool:
        return self.state is State.OPERATION_ENABLED and self.operational

    def torque_nm(self) -> float:
        """The target torque it applies, N·m (0 unless operation is enabled)."""
        return self.target * self.config.rated_torque / 1000.0 if self.torque_enabled else 0.0

    def fault(self, code: int, tick: int) -> list[can.Message]:
        """A fault of the node (its EMCY now, fault reaction at the next SYNC)."""
        if self.fault_code:
            return []
        self.fault_code, self.cause = code, True
        self.log.append((tick, f"fault: EMCY 0x{code:04X}"))
        return [self._emcy(code, 0x01)]

    def _emcy(self, code: int, register: int) -> can.Message:
        return can.Message(arbitration_id=self.ids["EMCY"], is_extended_id=False, check=False,
                           data=struct.pack("<HB5s", code, register, bytes(5)))

    # -- frames --------------------------------------------------------------------------------
    def handles(self, msg) -> bool:
        return not (msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id) and \
            msg.arbitration_id in (self.ids["NMT"], self.ids["SDO_RX"], self.ids["RPDO1"],
                                   self.ids["HOST_HEARTBEAT"], self.sync_id)

    def handle(self, msg, tick: int) -> list[can.Message]:
        """One frame of the host at the node's ``tick``: the frames it answers now. A SYNC
        returns nothing here; the emulator asks :meth:`on_sync` (the model steps between)."""
        cid, data = msg.arbitration_id, bytes(msg.data)
        self.net.sent = []
        if cid == self.ids["NMT"] and len(data) == self._nmt_frame.spec.dlc:
            nmt = self._nmt_frame.decode(data)
            if nmt["NodeId"] in (0, self.config.node):
                self._nmt(nmt["Command"], tick)
        elif cid == self.ids["SDO_RX"] and self.nmt in (PRE_OPERATIONAL, OPERATIONAL):
            self.local.sdo.on_request(cid, data, 0.0)
            self._settings()
        elif cid == self.ids["RPDO1"] and self.operational and len(data) == self.pdo.rpdo_dlc:
            self.controlword, self.target = self.pdo.rpdo_values(data)
        elif cid == self.ids["HOST_HEARTBEAT"] and len(data) == 1:
            self.host_heartbeat = tick
        return self.net.sent

    def _nmt(self, command: int, tick: int) -> None:
        """An NMT command, by the name the DBC's value table gives its specifier."""
        name = self._nmt_names.get(command)
        if name == "START":
            self.local.nmt._state = OPERATIONAL
        elif name == "STOP":
            self.local.nmt._state = STOPPED
        elif name == "ENTER_PRE_OPERATIONAL":
            self.local.nmt._state = PRE_OPERATIONAL
        elif name in ("RESET_NODE", "RESET_COMMUNICATION"):
            self.local.nmt._state = PRE_OPERATIONAL
            self.state = State.NOT_READY_TO_SWITCH_ON
            self.fault_code, self.cause = 0, False
            self.net.send_message(self.ids["HEARTBEAT"], [BOOT_UP])
        self.log.append((tick, f"NMT 0x{command:02X}: now {self.local.nmt.state.lower()}"))

    def on_sync(self, msg, tick: int, speed: float, torque: float) -> list[can.Message]:
        """A SYNC: the controlword takes effect, TPDO1 reports the state reached with the
        shaft's ``speed`` (rad/s) and the load's ``torque`` (N·m) sampled now."""
        if not self.operational:
            return []
        out = []
        data = bytes(msg.data)
        if data:
            if self.sync_counter is not None and data[0] != self.sync_counter % \
                    max(self.sync_overflow, 1) + 1:
                self.sync_gaps += 1
                self.log.append((tick, f"SYNC counter {data[0]} after {self.sync_counter}: "
                                       "SYNCs lost"))
            self.sync_counter = data[0]
        self.syncs += 1
        before = self.state
        fault = bool(self.fault_code) and (self.cause or before not in
                                           (State.FAULT_REACTION_ACTIVE, State.FAULT))
        self.state = transition(before, self.controlword, self._previous, fault)
        self._previous = self.controlword
        if before is not self.state:
            self.log.append((tick, f"CiA 402: {before.value} -> {self.state.value}"))
        if before is State.FAULT and self.state is State.SWITCH_ON_DISABLED:
            self.fault_code = 0          # fault reset: CiA 301's EMCY "error reset"
            out.append(self._emcy(0x0000, 0x00))
        velocity = round(speed / (VELOCITY_UNIT_RPM * RPM))
        unit = self.config.rated_torque / 1000.0
        actual = round(torque / unit) if self.torque_enabled else 0
        out.append(can.Message(arbitration_id=self.ids["TPDO1"], is_extended_id=False, check=False,
                               data=self.pdo.tpdo_payload(statusword_of(self.state), velocity,
                                                          max(-32768, min(32767, actual)))))
        return out

    def clear_cause(self) -> None:
        """The fault's cause has passed: a fault reset will now clear it."""
        self.cause = False

    def every_tick(self, tick: int) -> list[can.Message]:
        """Its heartbeat when due, and the host's heartbeat watched (0x1016)."""
        out = []
        period = self.heartbeat_ms
        if period and tick >= self._next_heartbeat and self.nmt != BOOT_UP:
            out.append(can.Message(arbitration_id=self.ids["HEARTBEAT"], is_extended_id=False,
                                   check=False, data=bytes((self.nmt,))))
            self._next_heartbeat = tick + max(1, round(period / 1000 / self.dt))
        timeout_ms = self.consumer_ms
        overdue = bool(timeout_ms) and self.operational and self.host_heartbeat is not None \
            and (tick - self.host_heartbeat) * self.dt * 1000 > timeout_ms
        if overdue:
            out += self.fault(EMCY_HEARTBEAT, tick)
        elif self.fault_code == EMCY_HEARTBEAT:
            self.cause = False
        return out


class Cia402Emulator(Emulator):
    """The bench emulator whose DC load is a CiA 402 node (see the module docstring)."""

    def __init__(self, params, dt: float, config: Cia402Config, accept_bench_ctrl: bool = False,
                 protocol_version: int | None = None, mapping=None,
                 detect_open_phases: bool = False):
        super().__init__(params, dt, accept_bench_ctrl, protocol_version, mapping,
                         detect_open_phases)
        self.cia402 = Cia402Node(config, dt)
        self._pending = None             # the HOST_CMD of this tick, stepped at the SYNC
        self._bench_ids = frozenset(f.frame_id for f in self.node.codec.protocol.frames
                                    if f.name not in CANOPEN_FRAMES)

    def handle(self, msg, tick: int) -> list[can.Message]:
        node = self.cia402
        # the bench protocol's frames first: an unconfigured node's SYNC is HOST_CMD's ID
        if msg.arbitration_id in self._bench_ids or not node.handles(msg):
            return super().handle(msg, tick)
        if msg.arbitration_id != node.sync_id:
            return node.handle(msg, tick)
        fb = self._sampled()
        out = node.on_sync(msg, tick, fb.drive.speed, fb.load.load_torque)
        self._step()
        return out

    def release(self, tick: int) -> list[can.Message]:
        return super().release(tick) + self.cia402.every_tick(tick)

    def _sampled(self):
        if self.fb is None:
            self.state, self.fb = self.model.step(self.state, BenchCommand(), self.open_mask)
        return self.fb

    def _command(self, cmd, tick: int) -> list[can.Message]:
        """HOST_CMD: the drive answers now; the model steps at this tick's SYNC."""
        self.counts.commands += 1
        self.last_command_tick = tick
        if self.latched and not cmd.drive_enable:
            self.counts.log.append((tick, f"{self.latched} latch cleared by a disabled HOST_CMD"))
            self.latched = ""
        if self._pending is not None:    # no SYNC came for the last one: step it now
            self._step()
        frames = [m for m in self._answer(cmd.tick) if m.arbitration_id != self._load_fb_id]
        self._pending = cmd
        return frames

    @property
    def _load_fb_id(self) -> int:
        return self.node.codec["LOAD_FB"].frame_id

    def _step(self) -> None:
        cmd, self._pending = self._pending, None
        node = self.cia402
        load_on = node.torque_enabled and not self.latched
        if cmd is None or self.latched:
            step = BenchCommand(tl_ref=node.torque_nm() if load_on else 0.0, load_enable=load_on)
        else:
            step = BenchCommand(cmd.speed_ref, node.torque_nm() if load_on else 0.0,
                                cmd.drive_enable, load_on, cmd.ftc_enable)
        self.state, self.fb = self.model.step(self.state, step, self.open_mask)


def emulator_for(mapping, params, dt: float, **kwargs) -> Emulator:
    """The emulator a mapping asks for: with a CiA 402 load when its ``load:`` says so."""
    if mapping is not None and mapping.cia402 is not None:
        return Cia402Emulator(params, dt, mapping.cia402, mapping=mapping, **kwargs)
    return Emulator(params, dt, mapping=mapping, **kwargs)


def node_receive_ids(config: Cia402Config) -> list[int]:
    """What the emulated node receives (its bus filter): NMT, SYNC, RPDO1, SDO, the host's
    heartbeat."""
    ids = config.cob_ids
    return [ids[k] for k in ("NMT", "SYNC", "RPDO1", "SDO_RX", "HOST_HEARTBEAT")]
