"""Debian's can-utils, clients no one here wrote, as witnesses of what is on the wire.

- ``candump -L`` records frames python-can sends, and python-can's ``LogReader`` reads that
  log back (the same frames, with the same kernel receive timestamps);
- ``cansend`` frames arrive in python-can as its documented syntax says (cansend's usage
  text: ``<can_id>#{data}`` for 11-bit IDs of 3 hex digits, 8 digits for 29-bit IDs,
  ``#R{len}`` for a remote frame);
- ``canplayer -I`` replays a log into a python-can receiver, in order and no faster than the
  log's timestamps.
"""

from __future__ import annotations

import shutil
import subprocess

import can
import pytest

pytestmark = [
    pytest.mark.vcan,
    pytest.mark.skipif(not shutil.which("candump"), reason="needs Debian's can-utils "
                       "(apt-get install can-utils; `tools/vcan prepare` does it as root)"),
]
TIMEOUT = 10.0


def frames() -> list[can.Message]:
    """A mix a log format must keep apart: 11/29-bit IDs, 0..8 bytes, a remote frame."""
    return [
        can.Message(arbitration_id=0x080, data=b"\xde\xad\xbe\xef", is_extended_id=False),
        can.Message(arbitration_id=0x7FF, data=bytes(range(8)), is_extended_id=False),
        can.Message(arbitration_id=0x000, data=b"", is_extended_id=False),
        can.Message(arbitration_id=0x1FFFFFFF, data=b"\x01", is_extended_id=True),
        can.Message(arbitration_id=0x123, is_remote_frame=True, dlc=2, is_extended_id=False),
    ]


def same_frame(a: can.Message, b: can.Message) -> bool:
    return a.equals(b, timestamp_delta=None, check_channel=False, check_direction=False)


def test_candump_log_of_python_can_frames_reads_back_with_log_reader(
        vcan_bus, open_bus, spawn, wait_receivers, tmp_path, can_channel):
    witness = open_bus()  # a python-can receiver beside candump, for the timestamps
    dump = spawn(["stdbuf", "-oL", "candump", "-L", can_channel])
    wait_receivers(3)  # vcan_bus, witness and candump are listening
    sent = frames()
    for msg in sent:
        vcan_bus.send(msg)
    seen = [witness.recv(TIMEOUT) for _ in sent]
    dump.wait_output(r"^\(.*\) \S+ 123#R", TIMEOUT)  # the last frame is in the log
    dump.stop()
    log = tmp_path / "dump.log"
    shutil.copy(dump.log, log)
    read = list(can.LogReader(log))
    assert len(read) == len(sent)
    for got, msg, witnessed in zip(read, sent, seen):
        assert same_frame(got, msg)
        assert got.channel == can_channel
        # candump and python-can both print the kernel's receive timestamp of the frame
        # (SO_TIMESTAMP / SO_TIMESTAMPNS): the log keeps it to the microsecond.
        assert got.timestamp == pytest.approx(witnessed.timestamp, abs=1.5e-6)


@pytest.mark.parametrize("text, expected", [
    ("080#DEADBEEF", can.Message(arbitration_id=0x080, data=b"\xde\xad\xbe\xef",
                                 is_extended_id=False)),
    ("12345678#", can.Message(arbitration_id=0x12345678, data=b"", is_extended_id=True)),
    ("7FF#11.22.33", can.Message(arbitration_id=0x7FF, data=b"\x11\x22\x33",
                                 is_extended_id=False)),
    ("123#R3", can.Message(arbitration_id=0x123, is_remote_frame=True, dlc=3,
                           is_extended_id=False)),
])
def test_cansend_frames_arrive_in_python_can(vcan_bus, can_channel, text, expected):
    subprocess.run(["cansend", can_channel, text], check=True, timeout=TIMEOUT)
    got = vcan_bus.recv(TIMEOUT)
    assert got is not None, f"cansend {text} never arrived"
    assert same_frame(got, expected)
    assert vcan_bus.recv(0.2) is None


def test_canplayer_replays_a_log_into_python_can(vcan_bus, can_channel, tmp_path):
    # A log written by hand in candump -L's format: (seconds) interface frame.
    log_lines = [(100.000, "100#11"), (100.050, "1ABCDEF0#2233"), (100.100, "200#R"),
                 (100.150, "7FF#")]
    log = tmp_path / "replay.log"
    log.write_text("".join(f"({t:.6f}) {can_channel} {frame}\n" for t, frame in log_lines))
    expected = [
        can.Message(arbitration_id=0x100, data=b"\x11", is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDEF0, data=b"\x22\x33", is_extended_id=True),
        can.Message(arbitration_id=0x200, is_remote_frame=True, dlc=0, is_extended_id=False),
        can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
    ]
    subprocess.run(["canplayer", "-I", str(log)], check=True, timeout=TIMEOUT)
    got = [vcan_bus.recv(TIMEOUT) for _ in expected]
    assert all(g is not None for g in got), got
    for g, e in zip(got, expected):
        assert same_frame(g, e)
    # canplayer waits out the log's gaps; the kernel timestamps cannot be closer than that
    # (minus a little for the timer, which may wake late but not early).
    span = got[-1].timestamp - got[0].timestamp
    assert span >= 0.9 * (log_lines[-1][0] - log_lines[0][0])
