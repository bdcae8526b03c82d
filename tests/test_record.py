"""Recording: python-can's own readers (an independent implementation) read back what the
recorder wrote, in order and with direction, for every format we promise — also when the
writer was never closed (a kill -9 after a flush)."""

import can
import pytest

from enps_drivers.dbc import load_protocol
from hil.errors import ConfigError
from hil.record import FRAME_FORMATS, FrameRecorder

PROTOCOL = load_protocol()
HOST_CMD, DRIVE_FB = (
    PROTOCOL.frame("HOST_CMD").frame_id,
    PROTOCOL.frame("DRIVE_FB").frame_id)


def frames(n):
    for i in range(n):
        yield can.Message(timestamp=1_700_000_000 + i * 1e-3, arbitration_id=(HOST_CMD, DRIVE_FB)[i % 2],
                          is_extended_id=False, data=bytes([i % 256, 1, 2, 3, 4, 5, 6, 7]))


@pytest.mark.parametrize("fmt", FRAME_FORMATS)
def test_roundtrip_in_order_with_direction(tmp_path, fmt):
    path = tmp_path / f"frames.{fmt}"
    sent = list(frames(500))
    with FrameRecorder(path) as rec:
        for i, m in enumerate(sent):
            rec.write(m, is_rx=bool(i % 2))
    back = list(can.LogReader(str(path)))
    assert len(back) == 500
    for i, (a, b) in enumerate(zip(sent, back)):
        assert (b.arbitration_id, bytes(b.data), b.is_extended_id) == (a.arbitration_id, bytes(a.data), False)
        assert b.is_rx == bool(i % 2)
        # ASC stores times relative to its start: compare intervals, not absolute times
        assert b.timestamp - back[0].timestamp == pytest.approx(a.timestamp - sent[0].timestamp, abs=1e-5)


@pytest.mark.parametrize("fmt", FRAME_FORMATS)
def test_flushed_frames_survive_an_unclosed_writer(tmp_path, fmt):
    path = tmp_path / f"frames.{fmt}"
    rec = FrameRecorder(path)
    for m in frames(300):
        rec.write(m, is_rx=True)
    rec.flush()
    # no close(): simulate the process dying here; read a copy of what is on disk
    copy = tmp_path / f"copy.{fmt}"
    copy.write_bytes(path.read_bytes())
    assert len(list(can.LogReader(str(copy)))) == 300
    rec.close()


def test_unknown_format_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="unknown frame log format 'trc'"):
        FrameRecorder(tmp_path / "x.trc")
