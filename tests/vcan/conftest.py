"""Helpers for tests on a real SocketCAN bus (every test here is marked ``vcan``).

For tests that run programs over the bus (``hil bench``, ``hil run``, can-utils):
- ``spawn(argv, ...)`` starts a process with its output in a file, stopped after the test;
  ``proc.wait_output(pattern)`` waits for a line, ``proc.stop()`` ends it (SIGINT first);
- ``wait_receivers(n)`` waits until ``n`` sockets listen on the channel (from the kernel's
  /proc/net/can receive lists), e.g. until the emulator has opened its bus, before sending;
- ``open_bus(**kwargs)`` opens more python-can buses, closed after the test;
- ``link.set(False)`` takes the channel down (``ip link``; root, or passwordless sudo), and the
  fixture brings it back up after the test whatever happens.
The guest is slow (one CPU, ~1 ms per round trip): allow generous timeouts, assert no timing.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import pytest
from vcan_helpers import CAN_CHANNEL, Background, receivers, wait_until

#: Where a program in the guest would be found (the virtual environment's scripts first).
VENV_BIN = Path(sys.executable).parent


@pytest.fixture
def spawn(tmp_path: Path):
    """``spawn(argv, env=None, cwd=None) -> Background``; every process is stopped afterwards."""
    started: list[Background] = []

    def start(argv: Sequence[str], env: dict[str, str] | None = None,
              cwd: Path | None = None) -> Background:
        name = Path(argv[0]).name
        proc = Background(argv, tmp_path / f"{name}-{len(started)}.out", env, cwd)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()


@pytest.fixture
def wait_receivers():
    """``wait_receivers(n, timeout=30)``: wait until ``n`` sockets listen on the channel."""
    def wait(n: int, timeout: float = 30.0) -> int:
        return wait_until(lambda: receivers() >= n and receivers(), timeout,
                          f"{n} receivers on {CAN_CHANNEL}")
    return wait


@pytest.fixture
def open_bus():
    """``open_bus(**kwargs)``: another python-can socketcan bus on the channel, closed after."""
    import can

    buses = []

    def open_(**kwargs) -> can.BusABC:
        buses.append(can.Bus(interface="socketcan", channel=CAN_CHANNEL, **kwargs))
        return buses[-1]

    yield open_
    for bus in buses:
        bus.shutdown()


def _ip_link(*args: str) -> subprocess.CompletedProcess:
    argv = ["ip", "link", *args]
    if os.geteuid() != 0:
        if not shutil.which("sudo"):
            pytest.skip("changing a link needs root (or passwordless sudo)")
        argv = ["sudo", "-n", *argv]
    return subprocess.run(argv, capture_output=True, text=True)


class Link:
    """The channel's state; the fixture puts it back (present and up) after the test."""

    def __init__(self, channel: str):
        self.channel = channel

    def _change(self, *args: str) -> None:
        done = _ip_link(*args)
        if done.returncode:
            pytest.skip(f"cannot change {self.channel}: {done.stderr.strip()}")

    def set(self, up: bool) -> None:
        """``ip link set CHANNEL up|down``."""
        self._change("set", self.channel, "up" if up else "down")

    def delete(self) -> None:
        """Remove the interface (vcan only: a hardware interface cannot go away like this)."""
        if not self.is_vcan():
            pytest.skip(f"{self.channel} is not a vcan interface")
        self._change("delete", self.channel)

    def create(self) -> None:
        """Create the vcan interface again and bring it up."""
        self._change("add", "dev", self.channel, "type", "vcan")
        self.set(True)

    def is_vcan(self) -> bool:
        shown = subprocess.run(["ip", "-details", "link", "show", self.channel],
                               capture_output=True, text=True).stdout
        return bool(re.search(r"^\s+vcan\b", shown, re.M))


@pytest.fixture
def link():
    link = Link(CAN_CHANNEL)
    yield link
    if not Path("/sys/class/net", CAN_CHANNEL).exists():
        _ip_link("add", "dev", CAN_CHANNEL, "type", "vcan")
    _ip_link("set", CAN_CHANNEL, "up")
