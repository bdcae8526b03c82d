"""``hil send`` on a virtual bus: the frame a listener receives decodes to the values given,
with a good E2E CRC and the counter advancing frame by frame."""

from __future__ import annotations

import uuid

import pytest

from enps_drivers import e2e
from enps_drivers.bus import open_bus
from enps_drivers.codec import Codec
from hil.cli import main


def test_sent_frames_decode_to_the_values_given():
    spec = f"virtual:send-{uuid.uuid4().hex[:8]}"
    codec = Codec()
    fc = codec["HOST_CMD"]
    with open_bus(spec) as listener:
        code = main(["send", "--bus", spec, "HOST_CMD", "SpeedRef=-123.4", "LoadTorqueRef=2.5",
                     "Tick=700", "FtcEnable=ON", "--count", "3", "--period", "0"])
        frames = [listener.recv(timeout=1) for _ in range(3)]
    assert code == 0
    assert all(m is not None and m.arbitration_id == 128 for m in frames)   # DBC: BO_ 128
    for n, m in enumerate(frames):
        v = fc.decode(bytes(m.data))
        # DBC scales: SpeedRef 0.1 rpm, LoadTorqueRef 0.001 N·m; the others 0 when not given
        assert v["SpeedRef"] == pytest.approx(-123.4) and v["LoadTorqueRef"] == pytest.approx(2.5)
        assert (v["Tick"], v["FtcEnable"], v["DriveEnable"], v["LoadEnable"]) == (700, 1, 0, 0)
        assert v["Counter"] == n
        # the CRC, recomputed from the AUTOSAR profile 1 rule with the DBC's data ID 45184
        assert v["CRC"] == e2e.p01_crc(45184, bytes(m.data), 0)
