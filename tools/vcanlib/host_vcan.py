"""vcan on the host's own kernel: is one up, can one be made, make or remove it."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
from pathlib import Path

IFF_UP = 0x1  # include/uapi/linux/if.h
ARPHRD_CAN = 280  # include/uapi/linux/if_arp.h: the link type of CAN interfaces


def link_up(name: str) -> bool:
    """True if ``name`` is a CAN interface that is administratively up."""
    net = Path("/sys/class/net", name)
    try:
        is_can = int((net / "type").read_text()) == ARPHRD_CAN
        return is_can and bool(int((net / "flags").read_text(), 16) & IFF_UP)
    except (OSError, ValueError):
        return False


def kernel_has_can() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        return True
    except OSError:
        return False


def _privileged(argv: list[str], interactive: bool) -> subprocess.CompletedProcess:
    """Run as root: directly if we are root, else through sudo (never prompting unless asked)."""
    if os.geteuid() != 0 and shutil.which("sudo"):
        argv = ["sudo", *([] if interactive else ["-n"]), *argv]
    return subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def up(name: str = "vcan0", interactive: bool = True) -> str | None:
    """Create and raise vcan ``name`` on this kernel. None on success, else why not."""
    if link_up(name):
        return None
    if shutil.which("modprobe"):
        _privileged(["modprobe", "vcan"], interactive)  # may be built in: ip link decides
    if not Path("/sys/class/net", name).exists():
        done = _privileged(["ip", "link", "add", "dev", name, "type", "vcan"], interactive)
        if done.returncode:
            return f"ip link add dev {name} type vcan: {done.stdout.strip()}"
    done = _privileged(["ip", "link", "set", "up", name], interactive)
    if done.returncode:
        return f"ip link set up {name}: {done.stdout.strip()}"
    return None


def down(name: str = "vcan0", interactive: bool = True) -> str | None:
    """Remove vcan ``name``. None on success (or if there was none), else why not."""
    if not Path("/sys/class/net", name).exists():
        return None
    done = _privileged(["ip", "link", "delete", name], interactive)
    return f"ip link delete {name}: {done.stdout.strip()}" if done.returncode else None
