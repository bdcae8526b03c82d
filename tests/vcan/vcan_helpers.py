"""Process and socket helpers for the vcan tests, shared by tests/vcan/conftest.py and the test
modules that keep a process for the whole module (a conftest cannot be imported by name)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Callable, Sequence

import pytest

CAN_CHANNEL = os.environ.get("HIL_CAN_CHANNEL", "vcan0")
# The kernel's per-device receive lists (net/can/proc.c); the error list is left out because a
# bus registers there only for error frames, in addition to its entry in one of these.
_RCVLISTS = ("rcvlist_all", "rcvlist_fil", "rcvlist_inv", "rcvlist_sff", "rcvlist_eff")


def wait_until(predicate: Callable[[], object], timeout: float, what: str) -> object:
    """Poll ``predicate`` until it returns something true; fail the test after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.02)


def receivers(channel: str = CAN_CHANNEL) -> int:
    """How many receive filters sockets have registered on ``channel`` (one per plain bus)."""
    count = 0
    for name in _RCVLISTS:
        try:
            text = Path("/proc/net/can", name).read_text()
        except OSError:
            continue
        count += sum(1 for line in text.splitlines() if line.split()[:1] == [channel])
    return count


class Background:
    """A process started for a test: output in a file, ended by ``stop()``."""

    def __init__(self, argv: Sequence[str], log: Path, env: dict[str, str] | None = None,
                 cwd: Path | None = None):
        self.argv, self.log = list(argv), log
        with open(log, "wb") as out:
            self.proc = subprocess.Popen(self.argv, stdout=out, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, cwd=cwd,
                                         env={**os.environ, **(env or {})})

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def wait_output(self, pattern: str, timeout: float = 120.0) -> re.Match:
        """Wait for ``pattern`` (a regex) in the output; fail if the process ends first. The
        default allows ``hil bench`` to compile the bench kernel before it says it is on (some
        20 s with numba's cache empty, more on the guest's one CPU beside a busy host)."""
        def found():
            match = re.search(pattern, self.output(), re.M)
            if not match and self.proc.poll() is not None:
                pytest.fail(f"{self.argv[0]} exited {self.proc.returncode} before printing "
                            f"{pattern!r}:\n{self.output()}")
            return match
        return wait_until(found, timeout, f"{pattern!r} from {self.argv[0]}")

    def wait(self, timeout: float = 60.0) -> int:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            pytest.fail(f"{self.argv[0]} still running after {timeout:g} s:\n{self.output()}")

    def stop(self, grace: float = 5.0) -> int:
        """SIGINT (what a user's Ctrl-C sends), then SIGKILL after ``grace`` seconds."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode
