"""System calls the UML guest's init needs and the host may have no tool for (no kmod here).

  guest_sys.py insmod MODULE.ko...   load modules from files, in dependency order
  guest_sys.py poweroff              sync and power the guest off at once

Constants: finit_module(2) is x86-64 syscall 313 (arch/x86/entry/syscalls/syscall_64.tbl);
LINUX_REBOOT_CMD_POWER_OFF is 0x4321FEDC (include/uapi/linux/reboot.h), both from the Linux
sources.
"""

import ctypes
import errno
import os
import sys

SYS_FINIT_MODULE = 313
LINUX_REBOOT_CMD_POWER_OFF = 0x4321FEDC

libc = ctypes.CDLL(None, use_errno=True)


def insmod(path: str) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        if libc.syscall(SYS_FINIT_MODULE, fd, b"", 0) != 0:
            code = ctypes.get_errno()
            if code != errno.EEXIST:  # already loaded (built in, or a second call)
                raise OSError(code, f"finit_module {path}: {os.strerror(code)}")
    finally:
        os.close(fd)


def poweroff() -> None:
    os.sync()
    libc.reboot(LINUX_REBOOT_CMD_POWER_OFF)
    raise OSError(ctypes.get_errno(), "reboot(POWER_OFF) failed")


if __name__ == "__main__":
    if sys.argv[1:2] == ["insmod"]:
        for module in sys.argv[2:]:
            insmod(module)
    elif sys.argv[1:] == ["poweroff"]:
        poweroff()
    else:
        sys.exit(__doc__)
