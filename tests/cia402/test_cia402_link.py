"""The host's CiA 402 link frame by frame, the COB-ID choice, the EDS against the bench
profile, and the bring-up over a python-can ``virtual`` bus with the emulator's node answering."""

from __future__ import annotations

import math
import threading

import can
import pytest

from enps_drivers.cia402 import Cia402Link, State, statusword_of
from enps_drivers.cia402_bringup import BringupError, bring_up
from enps_drivers.codec import EncodeError
from enps_drivers.dbc import load_protocol
from enps_drivers.receiver import Receiver, Verdict
from enps_drivers.codec import Codec
from hil.bench.cia402_node import Cia402Emulator
from hil.bench.process import serve
from hil.bench.profile import load_bench
from hil.profiles import resolve

DT = 1e-3
PROTOCOL = load_protocol()
# CiA 301, predefined connection set: COB-ID = function code (4 bits) << 7 | node ID
FUNCTION_CODE = {"NMT": 0b0000, "SYNC": 0b0001, "EMCY": 0b0001, "TPDO1": 0b0011,
                 "RPDO1": 0b0100, "SDO_TX": 0b1011, "SDO_RX": 0b1100, "HEARTBEAT": 0b1110}
NODE_FRAMES = ("EMCY", "TPDO1", "RPDO1", "SDO_TX", "SDO_RX", "HEARTBEAT")
HOST_NODE = 127          # the host's node ID as NMT master (docs/design/cia402.md)
# CiA 301, NMT node control: the command specifiers
NMT_COMMAND = {"START": 1, "STOP": 2, "ENTER_PRE_OPERATIONAL": 128, "RESET_NODE": 129,
               "RESET_COMMUNICATION": 130}


def predefined(name: str, node: int = 0) -> int:
    return FUNCTION_CODE[name] << 7 | node


def test_the_nodes_cob_ids_are_cia301s_predefined_set(mapping):
    """The node's own COB-IDs, read from its EDS (and canopen's SDO client), are CiA 301's
    defaults for its node ID; NMT is CiA 301's, the host's heartbeat that of its node ID."""
    cfg = mapping.cia402
    assert {n: cfg.cob_ids[n] for n in NODE_FRAMES} == {n: predefined(n, cfg.node)
                                                        for n in NODE_FRAMES}
    assert cfg.cob_ids["HOST_HEARTBEAT"] == predefined("HEARTBEAT", HOST_NODE)
    assert cfg.cob_ids["NMT"] == PROTOCOL.frame("NMT").frame_id == predefined("NMT")


def test_the_sync_is_the_dbcs_since_cia301s_default_is_host_cmd(mapping):
    cob_ids = mapping.cia402.cob_ids
    assert cob_ids["SYNC"] == PROTOCOL.frame("SYNC").frame_id
    assert PROTOCOL.by_id(predefined("SYNC")).name == "HOST_CMD"
    # above ESTOP in priority (a lower ID wins arbitration), below every other frame
    others = [f.frame_id for f in PROTOCOL.frames if f.name not in ("NMT", "ESTOP", "SYNC")]
    assert PROTOCOL.frame("ESTOP").frame_id < cob_ids["SYNC"] < min(others)


def test_cob_ids_collide_with_no_bench_frame(mapping):
    bench_ids = {f.frame_id for f in PROTOCOL.frames if f.name not in ("NMT", "SYNC")}
    assert not set(mapping.cia402.cob_ids.values()) & bench_ids
    # the defaults would: node 1 with SYNC at CiA 301's default hits three bench frames
    defaults = {predefined(n, 1) for n in NODE_FRAMES} | {predefined("SYNC")}
    assert {PROTOCOL.by_id(i).name for i in defaults & bench_ids} == \
        {"HOST_CMD", "HOST_RECEIPT", "DRIVE_FB2"}


def test_eds_rated_torque_is_the_dc_machine_of_the_bench_profile(mapping):
    dc = load_bench(resolve("bench", "")).dc_machine
    assert mapping.cia402.rated_torque == pytest.approx(dc.kphi * dc.i_max, abs=1e-3)


def link(mapping, **kw) -> Cia402Link:
    receiver = Receiver(Codec(), ())
    return Cia402Link(mapping.cia402, DT, receiver, timeout_ticks=3, **kw)


def tpdo(mapping, state=State.OPERATION_ENABLED, rpm=0.0, torque_nm=0.0) -> can.Message:
    """A TPDO1 as the node encodes it: 0x606C in 0.01 rpm, 0x6077 in ‰ of 4.58 N·m."""
    from enps_drivers.cia402 import PdoCodec
    data = PdoCodec(mapping.cia402).tpdo_payload(statusword_of(state), round(rpm * 100),
                                                 round(torque_nm / 4.58e-3))
    return can.Message(arbitration_id=mapping.cia402.cob_ids["TPDO1"], data=data,
                       is_extended_id=False)


def test_a_tpdo_answers_one_sync(mapping):
    ln = link(mapping)
    assert ln.receive(tpdo(mapping), 0) is Verdict.IMPLAUSIBLE_ECHO    # before any SYNC
    ln.transmit(0, 0.0, False, False)
    assert ln.receive(tpdo(mapping, rpm=100.0, torque_nm=1.0), 1) is Verdict.GOOD
    assert ln.si["speed"] == pytest.approx(100 * 2 * math.pi / 60)
    assert ln.si["torque"] == pytest.approx(round(1.0 / 4.58e-3) * 4.58e-3)
    assert ln.si["state"] == "RUNNING"
    assert ln.answered_tick == 0
    assert ln.receive(tpdo(mapping), 1) is Verdict.IMPLAUSIBLE_ECHO    # a second for one SYNC



def test_a_node_that_stalled_has_its_queued_answers_taken_one_per_sync_in_order(mapping):
    # CiA 301: a synchronous TPDO (transmission type 1) goes out after each SYNC received, so a
    # node that stalled sends one per SYNC it queued; the link timeout here is 3 ticks
    ln = link(mapping)
    for k in range(3):
        ln.transmit(k, 0.0, False, False)
    answered = []
    for _ in range(3):
        assert ln.receive(tpdo(mapping), 3) is Verdict.GOOD
        answered.append(ln.answered_tick)
    assert answered == [0, 1, 2]
    assert ln.receive(tpdo(mapping), 3) is Verdict.IMPLAUSIBLE_ECHO    # a fourth for three SYNCs
    # no more than the link timeout + 1 SYNCs wait for an answer: the older are given up
    for k in range(3, 10):
        ln.transmit(k, 0.0, False, False)
    assert [ln.receive(tpdo(mapping), 10) for _ in range(5)] == [Verdict.GOOD] * 4 + \
        [Verdict.IMPLAUSIBLE_ECHO]
    assert ln.answered_tick == 9

def test_tpdo_rejections(mapping):
    ln = link(mapping, torque_bound=5.0, speed_step=0.1)
    ln.transmit(0, 0.0, False, False)
    short = tpdo(mapping)
    short.data, short.dlc = short.data[:6], 6
    assert ln.receive(short, 1) is Verdict.WRONG_DLC
    assert ln.receive(tpdo(mapping, torque_nm=6.0), 1) is Verdict.IMPLAUSIBLE_VALUE
    assert ln.receive(tpdo(mapping, rpm=10.0), 1) is Verdict.GOOD
    ln.transmit(1, 0.0, False, False)
    # 0.1 rad/s per tick, two ticks' worth allowed: 10 rpm + 3 rad/s is beyond it
    assert ln.receive(tpdo(mapping, rpm=10.0 + 3 * 60 / (2 * math.pi)), 2) is Verdict.IMPLAUSIBLE_VALUE
    bad = tpdo(mapping)
    bad.data = bytes([0x0F & 0x0C, 0]) + bytes(bad.data[2:])      # statusword 0x000C: no state
    assert ln.receive(bad, 2) is Verdict.OUT_OF_RANGE
    heartbeat = mapping.cia402.cob_ids["HEARTBEAT"]
    assert ln.receive(can.Message(arbitration_id=heartbeat, data=b"\x33", is_extended_id=False),
                      2) is Verdict.OUT_OF_RANGE


def test_emcy_faults_until_its_error_reset(mapping):
    ln = link(mapping)
    ln.transmit(0, 0.0, False, False)
    ln.receive(tpdo(mapping), 1)
    emcy_id = mapping.cia402.cob_ids["EMCY"]
    emcy = can.Message(arbitration_id=emcy_id, data=bytes([0x10, 0x23, 0x01, 0, 0, 0, 0, 0]),
                       is_extended_id=False)
    assert ln.receive(emcy, 1) is Verdict.GOOD
    assert ln.si["state"] == "FAULT" and "EMCY 0x2310" in ln.fault_text()
    ln.receive(can.Message(arbitration_id=emcy_id, data=bytes(8), is_extended_id=False), 2)
    assert ln.si["state"] == "RUNNING"


def test_target_torque_in_per_mille_of_rated_and_refused_beyond_max(mapping):
    ln = link(mapping)
    assert ln.target_torque(1.0) == round(1000 / 4580 * 1000)
    with pytest.raises(EncodeError, match="0x6072"):
        ln.target_torque(4.6)
    with pytest.raises(EncodeError, match="not finite"):
        ln.target_torque(math.nan)


def test_the_host_frames_of_a_tick(mapping):
    ln = link(mapping)
    frames = ln.transmit(100, 0.0, False, False)
    # RPDO1 (controlword shutdown 0x0006, torque 0), SYNC counter 100 % 240 + 1, host heartbeat
    ids = mapping.cia402.cob_ids
    assert [(m.arbitration_id, bytes(m.data)) for m in frames] == [
        (ids["RPDO1"], bytes([0x06, 0, 0, 0])), (ids["SYNC"], bytes([101])),
        (ids["HOST_HEARTBEAT"], bytes([0x05]))]
    assert ln.transmit(101, 0.0, False, True)[0].data[0] == 0x02        # quick stop


@pytest.fixture
def virtual_pair(mapping):
    """The emulator serving its node on a virtual bus in a thread; the host's end of it."""
    channel = f"cia402-{id(mapping)}"
    node_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    host_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    bench = load_bench(resolve("bench", ""))
    emu = Cia402Emulator(bench, DT, mapping.cia402)
    stop = threading.Event()
    t = threading.Thread(target=serve, args=(emu, node_bus, DT),
                         kwargs={"stop_event": stop, "watchdog_ticks": None}, daemon=True)
    t.start()
    yield emu, host_bus
    stop.set()
    t.join(5)
    node_bus.shutdown()
    host_bus.shutdown()


def test_bring_up_over_a_bus(mapping, virtual_pair):
    import canopen
    emu, bus = virtual_pair
    net = canopen.Network(bus)
    net.connect()
    try:
        record = bring_up(net, mapping.cia402, DT, wait_heartbeat_s=2.0)
    finally:
        net.notifier.stop()
    node = emu.cia402
    assert node.read(0x1005) == PROTOCOL.frame("SYNC").frame_id and node.read(0x6060) == 10  # CST
    assert node.read(0x1006) == 1000 and node.read(0x1019) == 240
    assert node.operational and record["heartbeat"] == "OPERATIONAL"
    assert record["sdo_reads"]["0x6076"] == 4580


def test_canopens_nmt_master_speaks_the_dbcs_nmt(mapping):
    """canopen sends NMT itself: its frames must be the DBC's NMT (ID, layout, value table),
    whose command specifiers are CiA 301's."""
    assert dict(PROTOCOL.frame("NMT").signal("Command").choices) == \
        {code: name for name, code in NMT_COMMAND.items()}
    from enps_drivers.cia402_bringup import Loopback
    emu = Cia402Emulator(load_bench(resolve("bench", "")), DT, mapping.cia402)
    net = Loopback(lambda msg: emu.handle(msg, 0))
    bring_up(net, mapping.cia402, DT)
    nmt = Codec(PROTOCOL)["NMT"]
    sent = [nmt.spec.message.decode(bytes(m.data)) for m in net.sent
            if m.arbitration_id == nmt.frame_id]
    assert [(str(m["Command"]), m["NodeId"]) for m in sent] == \
        [("ENTER_PRE_OPERATIONAL", 0), ("START", mapping.cia402.node)]
    assert emu.cia402.operational


def test_bring_up_of_a_node_that_is_not_there(mapping, virtual_pair):
    import canopen
    from dataclasses import replace
    _, bus = virtual_pair
    net = canopen.Network(bus)
    net.connect()
    try:
        with pytest.raises(BringupError, match=r"CANopen node 5 .*0x1000.*No SDO response"):
            bring_up(net, replace(mapping.cia402, node=5), DT)
    finally:
        net.notifier.stop()


from hypothesis import given, settings, strategies as st   # noqa: E402


@settings(max_examples=200, deadline=None)
@given(status=st.integers(0, 0xFFFF), velocity=st.integers(-2**31, 2**31 - 1),
       torque=st.integers(-2**15, 2**15 - 1), cw=st.integers(0, 0xFFFF))
def test_compiled_pdo_layouts_are_canopens(mapping, status, velocity, torque, cw):
    from enps_drivers.cia402 import PdoCodec
    codec = PdoCodec(mapping.cia402)
    data = codec.tpdo_payload(status, velocity, torque)
    assert data == codec.tpdo_payload_canopen(status, velocity, torque)
    assert codec.tpdo_values(data) == codec.tpdo_values_canopen(data) == (status, velocity, torque)
    assert codec.rpdo_payload(cw, torque) == codec.rpdo_payload_canopen(cw, torque)
