"""HOST_RECEIPT: the host's count of the frames it received and the digest of the last one, as the
DBC's comments define them, checked with cantools and a CRC-16 written here from its definition."""

import can
import pytest

from enps_drivers.dbc import load_protocol
from enps_drivers.host import HostDrivers, frame_digest
from enps_drivers.mapping import BENCH_MAPPING, load_mapping
from hil.errors import ConfigError
from helpers import e2e_p01_crc

PROTOCOL = load_protocol()
DRIVE_FB, LOAD_FB = PROTOCOL.frame("DRIVE_FB").frame_id, PROTOCOL.frame("LOAD_FB").frame_id


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE bit by bit: polynomial 0x1021, initial 0xFFFF, MSB first, no final XOR
    (the DBC comment of HOST_RECEIPT.LastDigest)."""
    reg = 0xFFFF
    for byte in data:
        reg ^= byte << 8
        for _ in range(8):
            reg = ((reg << 1) ^ 0x1021 if reg & 0x8000 else reg << 1) & 0xFFFF
    return reg


def decode(msg):
    spec = PROTOCOL.by_id(msg.arbitration_id)
    return spec, spec.message.decode(bytes(msg.data), decode_choices=False)


def test_crc16_check_value():
    # the catalogue's check value of CRC-16/CCITT-FALSE (Greg Cook's CRC catalogue): "123456789"
    assert crc16_ccitt_false(b"123456789") == 0x29B1


@pytest.mark.parametrize("msg, can_id", [
    (can.Message(arbitration_id=DRIVE_FB, data=bytes(range(8)), is_extended_id=False), DRIVE_FB),
    (can.Message(arbitration_id=0x1ABCDE01, data=b"\x01", is_extended_id=True),
     0x1ABCDE01 | 0x80000000),                                    # linux/can.h CAN_EFF_FLAG
    (can.Message(arbitration_id=LOAD_FB, is_remote_frame=True, dlc=8, is_extended_id=False),
     LOAD_FB | 0x40000000),                                       # CAN_RTR_FLAG
    (can.Message(arbitration_id=0x004, is_error_frame=True, data=bytes(8), is_extended_id=False),
     0x004 | 0x20000000),                                         # CAN_ERR_FLAG
])
def test_digest_is_the_crc16_of_can_id_and_data(msg, can_id):
    expected = crc16_ccitt_false(can_id.to_bytes(4, "big") + bytes(msg.data))
    assert frame_digest(msg) == expected
    if not (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame):
        assert frame_digest((msg.arbitration_id, bytes(msg.data))) == expected


def test_receipt_counts_every_frame_received_and_names_the_last():
    host = HostDrivers()
    spec, v = decode(host.receipt(7))
    assert spec.name == "HOST_RECEIPT" and (v["Tick"], v["Drained"], v["LastDigest"]) == (7, 0, 0)
    # a good frame and garbage (bad CRC, unknown ID, error frame) all count
    good = host.codec["DRIVE_FB"].encode({"Counter": 0, "State": 1, "TickEcho": 0,
                                          "OpenPhaseMask": 0, "FtcActive": 0, "ShaftSpeed": 0.0,
                                          "MotorTorque": 0.0})
    received = [can.Message(arbitration_id=DRIVE_FB, data=good, is_extended_id=False),
                can.Message(arbitration_id=LOAD_FB, data=bytes(8), is_extended_id=False),
                can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False),
                can.Message(is_error_frame=True, arbitration_id=0x004, data=bytes(8),
                            is_extended_id=False)]
    for m in received:
        host.receive(m, 3)
    msg = host.receipt(70000)
    spec, v = decode(msg)
    assert v["Tick"] == 70000 % 65536 and v["Drained"] == len(received)
    assert v["LastDigest"] == crc16_ccitt_false((0x004 | 0x20000000).to_bytes(4, "big") + bytes(8))
    assert msg.data[spec.crc_byte] == e2e_p01_crc(spec.data_id, bytes(msg.data), spec.crc_byte)
    assert not msg.is_extended_id and msg.dlc == 8


def test_receipt_counter_and_count_wrap():
    host = HostDrivers()
    counters = [decode(host.receipt(k))[1]["Counter"] for k in range(16)]
    assert counters == list(range(15)) + [0]          # DBC: Counter 0..14
    host.drained = 65536 + 5                          # Drained is modulo 65536 (16 bits)
    assert decode(host.receipt(0))[1]["Drained"] == 5


def test_a_mapping_without_receipt_sends_none(tmp_path):
    text = BENCH_MAPPING.read_text().split("\nreceipt:")[0]
    (tmp_path / "m.yaml").write_text(text.replace("dbc: bench.dbc", f"dbc: {BENCH_MAPPING.parent / 'bench.dbc'}"))
    assert HostDrivers(load_mapping(tmp_path / "m.yaml")).receipt(1) is None


@pytest.mark.parametrize("receipt, words", [
    ("{tick: HOST_RECEIPT.Tick, drained: HOST_RECEIPT.Drained}", "receipt.digest: missing"),
    ("{tick: HOST_RECEIPT.Tick, drained: HOST_RECEIPT.Drained, digest: HOST_CMD.Tick}",
     "one frame"),
    ("{tick: HOST_RECEIPT.Tick, drained: HOST_CMD.SpeedRef, digest: HOST_RECEIPT.LastDigest}",
     "raw unsigned"),
])
def test_bad_receipt_mappings_name_the_key(tmp_path, receipt, words):
    text = BENCH_MAPPING.read_text().split("\nreceipt:")[0]
    text = text.replace("dbc: bench.dbc", f"dbc: {BENCH_MAPPING.parent / 'bench.dbc'}")
    (tmp_path / "m.yaml").write_text(text + f"\nreceipt: {receipt}\n")
    with pytest.raises(ConfigError, match=words):
        load_mapping(tmp_path / "m.yaml")
