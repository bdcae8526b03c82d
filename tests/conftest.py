"""Project-wide test setup: tests that need a real SocketCAN bus.

Tests marked ``vcan`` (every test under tests/vcan/ gets the mark automatically) open
``socketcan:$HIL_CAN_CHANNEL`` (default ``vcan0``) for real. Where no such interface is up they
are skipped with the reason; ``tools/vcan run -- .venv/bin/python -m pytest -m vcan`` runs them
with a vcan0 up, in a user-mode Linux guest where this kernel has no CAN. The header says
which kernel the bus belongs to, so a log shows that the suite ran on a real SocketCAN bus.
"""

from __future__ import annotations

import functools
import os
import platform
import socket
from pathlib import Path

import pytest

#: The CAN interface the vcan tests use; set HIL_CAN_CHANNEL=can0 to run them on hardware.
CAN_CHANNEL = os.environ.get("HIL_CAN_CHANNEL", "vcan0")
VCAN_DIR = Path(__file__).parent / "vcan"
IFF_UP = 0x1  # include/uapi/linux/if.h
ARPHRD_CAN = 280  # include/uapi/linux/if_arp.h


@functools.cache
def socketcan_missing(channel: str = CAN_CHANNEL) -> str | None:
    """Why ``channel`` cannot be used as a SocketCAN bus here, or None if it can."""
    try:
        sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as error:
        return f"this kernel has no SocketCAN (socket(AF_CAN): {error.strerror})"
    with sock:
        net = Path("/sys/class/net", channel)
        if not net.exists():
            return f"no {channel} interface here"
        try:
            if int((net / "type").read_text()) != ARPHRD_CAN:
                return f"{channel} is not a CAN interface"
            if not int((net / "flags").read_text(), 16) & IFF_UP:
                return f"{channel} is down (ip link set up {channel})"
            sock.bind((channel,))
        except (OSError, ValueError) as error:
            return f"cannot use {channel}: {error}"
    return None


def pytest_report_header(config: pytest.Config) -> list[str]:
    missing = socketcan_missing()
    if missing:
        return [f"SocketCAN: none ({missing}); vcan tests skip; "
                "run them with: tools/vcan run -- .venv/bin/python -m pytest -m vcan"]
    origin = os.environ.get("HIL_VCAN", "set up outside tools/vcan")
    return [f"SocketCAN: tests run on a real SocketCAN {CAN_CHANNEL}, kernel "
            f"{platform.release()} (uname -r); {CAN_CHANNEL} from: {origin}"]


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    """One closing line (shown even with -q) saying where the vcan tests ran, if they did."""
    ran = {outcome: sum(1 for r in terminalreporter.stats.get(outcome, [])
                        if getattr(r, "when", "call") == "call" and "vcan" in r.keywords)
           for outcome in ("passed", "failed")}
    if any(ran.values()):
        origin = os.environ.get("HIL_VCAN", "set up outside tools/vcan")
        terminalreporter.write_line(
            f"SocketCAN: {ran['passed']} vcan tests passed, {ran['failed']} failed, on a real "
            f"SocketCAN {CAN_CHANNEL}, kernel {platform.release()} ({origin})")


@pytest.hookimpl(tryfirst=True)  # before `-m` selection, so the added marks count
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if VCAN_DIR in Path(item.path).parents:
            item.add_marker(pytest.mark.vcan)
    missing = socketcan_missing()
    if missing:
        skip = pytest.mark.skip(reason=f"needs a real SocketCAN {CAN_CHANNEL}: {missing} "
                                       "(run: tools/vcan run -- .venv/bin/python -m pytest -m vcan)")
        for item in items:
            if item.get_closest_marker("vcan"):
                item.add_marker(skip)


@pytest.fixture
def can_channel() -> str:
    """The SocketCAN interface name the vcan tests use ($HIL_CAN_CHANNEL, default vcan0)."""
    return CAN_CHANNEL


@pytest.fixture
def vcan_bus():
    """An open python-can ``socketcan`` bus on $HIL_CAN_CHANNEL (vcan0); shut down afterwards."""
    import can

    bus = can.Bus(interface="socketcan", channel=CAN_CHANNEL)
    try:
        yield bus
    finally:
        bus.shutdown()


@pytest.fixture
def home(tmp_path, monkeypatch):
    """An empty HOME and no CAN_* variables: python-can's configuration is what a test writes
    (the bus-option tests of tests/drivers and tests/bad_input)."""
    monkeypatch.setenv("HOME", str(tmp_path))
    for name in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(name, raising=False)
    return tmp_path
