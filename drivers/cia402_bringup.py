"""Bring-up of the CiA 402 load, before the host's first tick (not replayed: recorded in the
manifest). canopen's SDO client and NMT master do the work on a ``canopen.Network``: over the
host's bus (its notifier runs only here, stopped before the first tick), or, in ``hil sil``, on
:class:`Loopback`, which hands each frame to the emulator in the same thread.

Steps: NMT pre-operational; SDO writes of what the host decides (SYNC COB-ID 0x1005: the DBC's
SYNC; its counter 0x1019, the cycle period 0x1006, heartbeats 0x1017 and 0x1016, CST in 0x6060)
and of the PDOs as the EDS maps them (canopen's ``PdoMap.save``: disable, map, enable); SDO reads checked against
the EDS (device type 0x1000 is CiA 402, 0x6502 supports CST, 0x6076 is the EDS's rated torque,
0x6061 displays CST); NMT start. Any refusal is one line naming the node and the object.
"""

from __future__ import annotations

import hashlib

from enps_drivers.errors import BusError

from enps_drivers.cia402 import CST_MODE, HOST_NODE_ID, SYNC_OVERFLOW, Cia402Config


class BringupError(BusError):
    """The CiA 402 node refused or did not answer its configuration."""


def configuration(config: Cia402Config, dt: float) -> list[tuple[int, int, int, str]]:
    """The SDO writes the host makes, in order: (index, subindex, value, why)."""
    consumer_ms = round(config.consumer_ticks(dt) * dt * 1000)
    return [
        (0x1006, 0, 0, "cycle period 0 while the SYNC counter is set (CiA 301)"),
        (0x1005, 0, config.cob_ids["SYNC"], "SYNC COB-ID: the DBC's SYNC, since CiA 301's "
                                            "default is the bench protocol's HOST_CMD"),
        (0x1019, 0, SYNC_OVERFLOW, "SYNC with counter 1..240"),
        (0x1006, 0, round(dt * 1e6), "communication cycle period: the host tick, µs"),
        (0x1017, 0, config.heartbeat_ms, "producer heartbeat, ms"),
        (0x1016, 1, HOST_NODE_ID << 16 | consumer_ms, "consumer heartbeat: the host's, ms"),
        (0x6060, 0, CST_MODE, "modes of operation: cyclic synchronous torque"),
    ]


class Loopback:
    """A canopen Network whose frames go to ``peer(msg) -> [answers]`` at once (same thread)."""

    def __new__(cls, peer):
        import can
        import canopen

        class _Loopback(canopen.Network):
            def send_message(self, can_id, data, remote=False):
                msg = can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False)
                self.sent.append(msg)
                for answer in peer(msg):
                    self.notify(answer.arbitration_id, bytes(answer.data), 0.0)

        net = _Loopback()
        net.sent = []
        return net


def bring_up(network, config: Cia402Config, dt: float, wait_heartbeat_s: float | None = None
             ) -> dict:
    """Configure and start the node on ``network`` (a connected ``canopen.Network``); returns
    what was done and read, for the manifest.

    :raises BringupError: an SDO refused or unanswered, or the node is not what the EDS says
    """
    import canopen
    from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

    node = canopen.RemoteNode(config.node, config.object_dictionary())
    network.add_node(node)
    where = f"CANopen node {config.node} ({config.eds.name})"
    record = {"node": config.node, "eds": config.eds.name,
              "eds_sha256": hashlib.sha256(config.eds_text.encode("latin-1")).hexdigest(),
              "cob_ids": {k: f"0x{v:03X}" for k, v in config.cob_ids.items()},
              "nmt": [], "sdo_writes": [], "sdo_reads": {}}

    def entry(index, sub):
        obj = node.sdo[index]
        return obj if isinstance(node.object_dictionary[index],
                                 canopen.objectdictionary.ODVariable) else obj[sub]

    def name_of(index, sub):
        return f"0x{index:04X}" + (f"sub{sub}" if sub else "")

    def write(index, sub, value, why):
        try:
            entry(index, sub).raw = value
        except SdoAbortedError as exc:
            raise BringupError(f"{where}: SDO write {name_of(index, sub)} = {value} refused: "
                               f"{exc}") from None
        except SdoCommunicationError as exc:
            raise BringupError(f"{where}: SDO write {name_of(index, sub)}: {exc} (is the node "
                               "on the bus?)") from None
        record["sdo_writes"].append([name_of(index, sub), value, why])

    def read(index, sub=0):
        try:
            value = entry(index, sub).raw
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise BringupError(f"{where}: SDO read {name_of(index, sub)}: {exc}") from None
        record["sdo_reads"][name_of(index, sub)] = value
        return value

    network.nmt.send_command(config.nmt_command("ENTER_PRE_OPERATIONAL"))   # every node
    record["nmt"].append("pre-operational")
    device = read(0x1000)
    if device & 0xFFFF != 402:
        raise BringupError(f"{where}: device type 0x1000 = 0x{device:08X} is not a CiA 402 drive")
    for sub in (1, 2, 3, 4):
        read(0x1018, sub)
    if not read(0x6502) & 1 << 9:
        raise BringupError(f"{where}: 0x6502 supported drive modes lacks cyclic synchronous "
                           "torque (bit 9)")
    rated = read(0x6076)
    if rated != round(config.rated_torque * 1000):
        raise BringupError(f"{where}: motor rated torque 0x6076 = {rated} mN·m, the EDS says "
                           f"{round(config.rated_torque * 1000)}: torques would be scaled wrong")
    for index, sub, value, why in configuration(config, dt):
        write(index, sub, value, why)
    for pdos in (node.rpdo, node.tpdo):             # the PDOs exactly as the EDS maps them
        pdos.read(from_od=True)
        for number in (1,):
            pdos[number].enabled = True
        try:
            pdos.save()
        except SdoAbortedError as exc:
            raise BringupError(f"{where}: PDO configuration refused: {exc}") from None
        except SdoCommunicationError as exc:
            raise BringupError(f"{where}: PDO configuration: {exc}") from None
    record["sdo_writes"].append(["RPDO1/TPDO1", "as the EDS maps them", "0x1400/0x1600, "
                                 "0x1800/0x1A00"])
    if read(0x6061) != CST_MODE:
        raise BringupError(f"{where}: modes of operation display 0x6061 is not CST ({CST_MODE})")
    node.nmt.send_command(config.nmt_command("START"))
    record["nmt"].append("start")
    if wait_heartbeat_s is not None:
        try:
            state = node.nmt.wait_for_heartbeat(wait_heartbeat_s)
        except canopen.nmt.NmtError:
            raise BringupError(f"{where}: no heartbeat within {wait_heartbeat_s:g} s after NMT "
                               "start") from None
        record["heartbeat"] = state
    return record


def bring_up_on_bus(bus, config: Cia402Config, dt: float, heartbeat_s: float = 2.0) -> dict:
    """:func:`bring_up` over the host's open bus: canopen's notifier reads it only until the
    node's heartbeat says it started, then stops (the bus stays open for the run)."""
    import canopen
    network = canopen.Network(bus)
    network.connect()
    try:
        record = bring_up(network, config, dt, wait_heartbeat_s=heartbeat_s)
    finally:
        network.notifier.stop()
        network.bus = None           # the host's: not canopen's to shut down
    record["canopen"] = canopen.__version__
    return record


def bring_up_in_process(emulator, config: Cia402Config, dt: float) -> dict:
    """:func:`bring_up` of an emulator's node in this thread (``hil sil``)."""
    import canopen
    record = bring_up(Loopback(lambda msg: emulator.handle(msg, 0)), config, dt)
    record["canopen"] = canopen.__version__
    return record
