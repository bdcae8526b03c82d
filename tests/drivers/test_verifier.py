"""The receiver's one-call check of a frame (enps_drivers.codec.FrameCodec.verifier): for any payload
and DLC, the verdict of the first of the DBC's checks that fails — length, the E2E CRC
(enps_drivers.e2e.p01_crc, the AUTOSAR-vector-tested reference), every raw value in its DBC range —
and otherwise the values cantools decodes."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from enps_drivers.codec import Codec
from enps_drivers.dbc import load_protocol
from enps_drivers.e2e import p01_crc

OTHER = Path(__file__).parent / "data" / "other_bench.dbc"
WRONG, BAD, RANGE = object(), object(), object()


def _reference(fc, p: bytes, dlc: int):
    spec = fc.spec
    if dlc != spec.dlc or len(p) != spec.dlc:
        return WRONG
    if spec.protected and p[spec.crc_byte] != p01_crc(spec.data_id, p, spec.crc_byte):
        return BAD
    return RANGE if fc.out_of_range(p) else fc.decode_cantools(p)


def _payloads(fc, rng):
    n = fc.spec.dlc
    for _ in range(300):
        p = bytearray(rng.getrandbits(8) for _ in range(n))
        if fc.spec.protected and rng.random() < 0.8:      # most with a good CRC: the range check
            p[fc.spec.crc_byte] = p01_crc(fc.spec.data_id, p, fc.spec.crc_byte)
        yield bytes(p), n
    yield bytes(n + 1), n + 1
    yield bytes(n - 1), n - 1
    yield bytes(n), n + 1                                   # a DLC its data does not have


@pytest.mark.parametrize("dbc", [None, OTHER], ids=["bench", "other"])
def test_the_verifier_gives_the_first_failing_check_or_the_cantools_values(dbc):
    codec = Codec(load_protocol(dbc) if dbc else None)
    checked = 0
    for fc in codec.frames.values():
        verify = fc.verifier(WRONG, BAD, RANGE)
        rng = random.Random(fc.name)
        for p, dlc in _payloads(fc, rng):
            want, got = _reference(fc, p, dlc), verify(p, dlc)
            assert got is want if want in (WRONG, BAD, RANGE) else got == want, (fc.name, p.hex())
            checked += isinstance(want, dict)
    assert checked > 100                                   # the values path was exercised
