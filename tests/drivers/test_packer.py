"""The positional packers the senders build once (enps_drivers.codec.FrameCodec.packer): the same
bytes as cantools for the same values in any order, SI divisors applied as the value / factor,
the same refusals."""

from __future__ import annotations

import random

import pytest

from enps_drivers.codec import Codec, EncodeError


def _in_range(sig, rng):
    lo = sig.minimum if sig.minimum is not None else 0
    hi = sig.maximum if sig.maximum is not None else 1
    raw = rng.randint(round((lo - sig.offset) / sig.scale), round((hi - sig.offset) / sig.scale))
    return raw * sig.scale + sig.offset


@pytest.mark.parametrize("frame", ["HOST_CMD", "HOST_RECEIPT", "DRIVE_FB", "DRIVE_FB2", "LOAD_FB"])
def test_a_packer_in_any_order_gives_cantools_bytes(frame):
    fc = Codec()[frame]
    rng = random.Random(frame)
    for _ in range(200):
        values = {s.name: _in_range(s, rng) for s in fc.spec.signals if s.name in fc.inputs}
        order = list(fc.inputs)
        rng.shuffle(order)
        divisors = {order[0]: 2.0}
        args = [values[n] * 2.0 if n == order[0] else values[n] for n in order]
        assert fc.packer(tuple(order), divisors)(*args) == fc.encode_cantools(values)


def test_a_packer_refuses_what_encode_refuses_and_takes_every_input_once():
    fc = Codec()["DRIVE_FB"]
    order = tuple(fc.inputs)
    good = {"Counter": 1, "State": 2, "TickEcho": 3, "OpenPhaseMask": 0, "FtcActive": 0,
            "ShaftSpeed": 100.0, "MotorTorque": 1.0}
    bad = dict(good, ShaftSpeed=4000.0)          # the DBC's range is ±3000 rpm
    with pytest.raises(EncodeError, match="DRIVE_FB.ShaftSpeed.*above maximum 3000"):
        fc.packer(order)(*(bad[n] for n in order))
    with pytest.raises(EncodeError, match="not a number"):
        fc.packer(order)(*(dict(good, State="x")[n] for n in order))
    with pytest.raises(ValueError, match="every input signal once"):
        fc.packer(order[:-1])
