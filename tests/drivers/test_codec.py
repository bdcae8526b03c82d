"""The compiled fast path against cantools (an independent implementation), both directions.

Values are drawn across each signal's whole DBC range (every raw integer the range encodes to,
and arbitrary floats in [min, max]); payloads are arbitrary 8-byte strings.
"""

import math

import pytest
from hypothesis import given, settings, strategies as st

from enps_drivers.codec import Codec, EncodeError
from helpers import e2e_p01_crc

CODEC = Codec()
FRAMES = list(CODEC.frames.values())


def _raw_range(sig):
    lo = round((sig.minimum - sig.offset) / sig.scale)
    hi = round((sig.maximum - sig.offset) / sig.scale)
    return lo, hi


def _values(fc, data):
    values = {}
    for s in fc.spec.signals:
        if s.name not in fc.inputs:
            continue
        lo, hi = _raw_range(s)
        if s.scale != 1 and data.draw(st.booleans()):
            values[s.name] = data.draw(st.floats(s.minimum, s.maximum, allow_nan=False))
        else:
            values[s.name] = data.draw(st.integers(lo, hi)) * s.scale + s.offset
    return values


@pytest.mark.parametrize("fc", FRAMES, ids=lambda f: f.name)
@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_encode_identical_to_cantools(fc, data):
    values = _values(fc, data)
    payload = fc.encode(values)
    msg = fc.spec.message
    crc = {}
    if fc.spec.protected:   # CRC by the independent AUTOSAR-chained reference
        crc = {"CRC": e2e_p01_crc(fc.spec.data_id, payload, fc.spec.crc_byte)}
        assert payload[fc.spec.crc_byte] == crc["CRC"]
    reference = msg.encode({**values, **crc}, scaling=True, strict=True)
    assert payload == bytes(reference)
    decoded = msg.decode(payload, decode_choices=False)
    for name, x in values.items():
        assert math.isclose(decoded[name], x, abs_tol=abs(fc.spec.signal(name).scale) / 2 + 1e-12)


@pytest.mark.parametrize("fc", FRAMES, ids=lambda f: f.name)
@settings(max_examples=300, deadline=None)
@given(payload=st.binary(min_size=8, max_size=8))
def test_decode_identical_to_cantools(fc, payload):
    reference = fc.spec.message.decode(payload, decode_choices=False, scaling=True)
    assert fc.decode(payload) == reference
    outside = [s.name for s in fc.spec.signals
               if not s.minimum - abs(s.scale) / 2 <= reference[s.name] <= s.maximum + abs(s.scale) / 2]
    checked = fc.decode_checked(payload)
    assert (checked is None) == bool(outside)
    assert fc.out_of_range(payload) == outside
    if checked is not None:
        assert checked == reference


def _good(name):
    fc = CODEC[name]
    return fc, {s.name: (s.minimum + s.maximum) / 2 if s.scale != 1 else int(s.minimum)
                for s in fc.spec.signals if s.name in fc.inputs}


@pytest.mark.parametrize("path", ["encode", "encode_cantools"])
@pytest.mark.parametrize("bad,pattern", [
    (None, r"HOST_CMD\.SpeedRef: missing"),
    (float("nan"), r"HOST_CMD\.SpeedRef: NaN"),
    (3000.05, r"HOST_CMD\.SpeedRef: 3000\.05 rpm above maximum 3000"),
    (-3001, r"HOST_CMD\.SpeedRef: -3001 rpm below minimum -3000"),
    (float("inf"), r"HOST_CMD\.SpeedRef: inf rpm above maximum 3000"),
    ("fast", r"HOST_CMD\.SpeedRef: not a number: 'fast'"),
])
def test_encoder_refuses_with_frame_signal_limit_value(path, bad, pattern):
    fc, values = _good("HOST_CMD")
    if bad is None:
        del values["SpeedRef"]
    else:
        values["SpeedRef"] = bad
    with pytest.raises(EncodeError, match=pattern) as info:
        getattr(fc, path)(values)
    assert f"0x{fc.frame_id:03X}" in str(info.value)   # the frame is named by its ID


def test_counter_outside_profile1_range_is_refused():
    fc, values = _good("DRIVE_FB")
    values["Counter"] = 15  # profile 1 never sends 15
    with pytest.raises(EncodeError, match="DRIVE_FB.Counter: 15 above maximum 14"):
        fc.encode(values)
