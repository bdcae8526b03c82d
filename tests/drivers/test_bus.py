"""Opening buses: spec parsing, one-line errors, receive filters (virtual bus; vcan where up).

This machine's kernel has no AF_CAN: socketcan is exercised here only through its error path;
the vcan-marked test runs on a real vcan0 (tools/vcan run).
"""

import socket
import uuid

import can
import pytest

from enps_drivers.dbc import load_protocol
from hil.errors import BusError

from enps_drivers.bus import BusConfig, open_bus, parse_spec

PROTOCOL = load_protocol()
DRIVE_FB = PROTOCOL.frame("DRIVE_FB").frame_id


@pytest.mark.parametrize("spec,expected", [
    ("socketcan:vcan0", BusConfig("socketcan", "vcan0")),
    ("socketcan:can0@1000000", BusConfig("socketcan", "can0", 1000000)),
    ("virtual:bench", BusConfig("virtual", "bench")),
    ("pcan:PCAN_USBBUS1@500000", BusConfig("pcan", "PCAN_USBBUS1", 500000)),
    ("kvaser:0", BusConfig("kvaser", "0")),
    ("udp_multicast:239.74.163.2", BusConfig("udp_multicast", "239.74.163.2")),
    # python-can's slcan reads CHANNEL@N as its serial speed (slcanBus: channel.split("@"))
    ("slcan:/dev/ttyACM0@115200", BusConfig("slcan", "/dev/ttyACM0", kwargs={"tty_baudrate": 115200})),
])
def test_parse_spec(spec, expected):
    assert parse_spec(spec) == expected


@pytest.mark.parametrize("spec", ["vcan0", ":vcan0", "socketcan:vcan0@fast", "socketcan:x@-5"])
def test_malformed_spec(spec):
    with pytest.raises(BusError):
        parse_spec(spec)


def _one_line(exc_info):
    text = str(exc_info.value)
    assert "\n" not in text and text
    return text


def test_unknown_interface():
    with pytest.raises(BusError) as info:
        open_bus("warpdrive:0")
    assert "unknown CAN interface 'warpdrive'" in _one_line(info)


def test_socketcan_absent_channel_or_kernel():
    # either this kernel has no AF_CAN (here) or the interface does not exist (elsewhere)
    with pytest.raises(BusError) as info:
        open_bus("socketcan:hilnope0")
    text = _one_line(info)
    assert text.startswith("socketcan:hilnope0: ")
    assert "no SocketCAN" in text or "no such CAN interface" in text


def test_missing_vendor_library():
    pytest.importorskip("can.interfaces.pcan")
    with pytest.raises(BusError) as info:
        open_bus("pcan:PCAN_USBBUS1@500000")
    assert "vendor library" in _one_line(info) or "PCAN" in _one_line(info)


@pytest.mark.skipif([n for _, n in socket.if_nameindex() if n != "lo"] == [],
                    reason="this namespace holds only loopback")
def test_udp_multicast_refused_outside_loopback_namespace():
    with pytest.raises(BusError) as info:
        open_bus("udp_multicast:239.74.163.2")
    assert "only loopback" in _one_line(info)


def _exchange(rx, tx):
    tx.send(can.Message(arbitration_id=0x555, data=b"\x01", is_extended_id=False))
    tx.send(can.Message(arbitration_id=DRIVE_FB, data=b"\x02", is_extended_id=False))
    first = rx.recv(timeout=1.0)
    second = rx.recv(timeout=0.05)
    return first, second


def test_virtual_bus_with_receive_filter():
    channel = f"hil-test-{uuid.uuid4().hex}"
    with open_bus(f"virtual:{channel}", receive_ids=[DRIVE_FB]) as rx, \
            open_bus(f"virtual:{channel}") as tx:
        first, second = _exchange(rx, tx)
    assert first.arbitration_id == DRIVE_FB and second is None


def test_no_spec_uses_python_can_configuration(monkeypatch):
    channel = f"hil-env-{uuid.uuid4().hex}"
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", channel)
    with open_bus(None) as rx, open_bus(f"virtual:{channel}") as tx:
        tx.send(can.Message(arbitration_id=DRIVE_FB, data=b"\x02", is_extended_id=False))
        assert rx.recv(timeout=1.0).arbitration_id == DRIVE_FB


@pytest.mark.vcan
def test_socketcan_kernel_filter(can_channel, vcan_bus):
    with open_bus(f"socketcan:{can_channel}", receive_ids=[DRIVE_FB]) as rx:
        first, second = _exchange(rx, vcan_bus)
    assert first.arbitration_id == DRIVE_FB and second is None
