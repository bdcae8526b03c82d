"""CRC-8 SAE J1850 and E2E profile 1 against published check values and vectors."""

import pytest
from hypothesis import given, strategies as st

from enps_drivers import e2e
from helpers import crc8_bitwise, e2e_p01_crc


def test_check_value():
    # CRC-8/SAE-J1850 check value (reveng CRC catalogue; AUTOSAR SWS CRC Library): "123456789"
    assert e2e.crc8_sae_j1850(b"123456789") == 0x4B


# AUTOSAR SWS CRC Library (R20-11), 8-bit SAE J1850 CRC calculation, table of check values
# (the same table is reproduced in public AUTOSAR CRC test suites)
AUTOSAR_VECTORS = [
    ("00 00 00 00", 0x59),
    ("F2 01 83", 0x37),
    ("0F AA 00 55", 0x79),
    ("00 FF 55 11", 0xB8),
    ("33 22 55 AA BB CC DD EE FF", 0xCB),
    ("92 6B 55", 0x8C),
    ("FF FF FF FF", 0x74),
]


@pytest.mark.parametrize("data,crc", AUTOSAR_VECTORS)
def test_autosar_vectors(data, crc):
    assert e2e.crc8_sae_j1850(bytes.fromhex(data)) == crc


@pytest.mark.parametrize("data,crc", AUTOSAR_VECTORS)
def test_autosar_vectors_byte_by_byte(data, crc):
    # Crc_CalculateCRC8 called once per byte, each later call with first_call FALSE
    raw = bytes.fromhex(data)
    result = e2e.crc8_sae_j1850(raw[:1])
    for b in raw[1:]:
        result = e2e.crc8_sae_j1850(bytes([b]), result, first_call=False)
    assert result == crc


def test_e2e_profile1_published_vectors():
    # autosar-e2e (PyPI, tests of e2e_p01_protect, data ID mode BOTH): 8 zero bytes, data ID
    # 0x123, CRC at byte 0, counter nibble in byte 1: counter 0 -> CRC 0xCC, counter 1 -> 0x91
    assert e2e.p01_crc(0x123, bytes(8), 0) == 0xCC
    assert e2e.p01_crc(0x123, bytes([0, 1, 0, 0, 0, 0, 0, 0]), 0) == 0x91


@given(st.binary(min_size=0, max_size=16))
def test_table_crc_equals_bitwise_definition(data):
    assert e2e.crc8_sae_j1850(data) == crc8_bitwise(data)


@given(st.integers(0, 0xFFFF), st.binary(min_size=8, max_size=8), st.integers(0, 7))
def test_p01_equals_autosar_chaining(data_id, payload, crc_byte):
    expected = e2e_p01_crc(data_id, payload, crc_byte)
    assert e2e.p01_crc(data_id, payload, crc_byte) == expected
    assert e2e.p01_crc_function(data_id, crc_byte, 8)(payload) == expected


def test_counter_arithmetic_profile1_wraps_after_14():
    # E2E profile 1: counter 0..14, 14 is followed by 0
    assert e2e.next_counter(14, 15) == 0
    assert e2e.counter_delta(14, 0, 15) == 1
    assert e2e.counter_delta(3, 3, 15) == 0
    assert e2e.counter_delta(13, 2, 15) == 4
