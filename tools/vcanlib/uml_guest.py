"""Run one command inside a user-mode Linux guest that has a vcan0 up.

The guest's root is the host's / (hostfs), so the command sees the same files, checkout and
virtual environment. Its stdout and stderr are the guest's consoles tty0 and tty1, which UML
writes to two pipes that this module copies to our own stdout and stderr as the bytes arrive
(pipes rather than our descriptors, so UML never changes their flags under the caller). The
guest writes the command's exit status to a file in a per-run directory; after a time limit
the guest's whole process group is killed.
"""

from __future__ import annotations

import io
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import BinaryIO, Sequence

from .debian_uml import UmlKernel

HERE = Path(__file__).resolve().parent
TIMED_OUT = 124  # the exit status of coreutils' timeout(1)
NO_STATUS = 125  # the guest ended without reporting one (setup failed, or it crashed)
#: Set in the guest's environment: how the vcan0 came to be (tests print it in their header).
MARK = "HIL_VCAN"
# Not carried into the guest: they describe the host shell, not the caller's intent.
_HOST_ONLY = {"PWD", "OLDPWD", "SHLVL", "_"}


def _pump(source: BinaryIO, sink: BinaryIO) -> None:
    while chunk := os.read(source.fileno(), 65536):
        sink.write(chunk)
        sink.flush()


def _write_run_files(run: Path, kernel: UmlKernel, argv: Sequence[str], cwd: str,
                     channel: str, out_is_tty: bool) -> None:
    env = {k: v for k, v in os.environ.items() if k.isidentifier() and k not in _HOST_ONLY}
    env[MARK] = f"uml {kernel.package}"
    if not out_is_tty:  # the guest's stdout is a tty; keep colour out of logs
        env.setdefault("NO_COLOR", "1")
        env.setdefault("PY_COLORS", "0")
    (run / "env.sh").write_text("".join(f"export {k}={shlex.quote(v)}\n"
                                        for k, v in env.items()))
    size = shutil.get_terminal_size()
    params = {
        "VCAN_D": str(HERE), "VCAN_PYTHON": os.path.realpath(sys.executable),
        "VCAN_CHANNEL": channel, "VCAN_CWD": cwd,
        "VCAN_COLS": str(size.columns), "VCAN_ROWS": str(size.lines),
    }
    lines = [f"{k}={shlex.quote(v)}" for k, v in params.items()]
    lines.append("VCAN_MODULES=(" + " ".join(shlex.quote(str(m)) for m in kernel.modules) + ")")
    lines.append("VCAN_CMD=(" + " ".join(shlex.quote(a) for a in argv) + ")")
    (run / "params.sh").write_text("\n".join(lines) + "\n")
    bash = shutil.which("bash") or "/bin/bash"
    init = run / "init"
    init.write_text(f"#!{bash}\nexec {bash} {shlex.quote(str(HERE / 'guest-init'))} "
                    f"{shlex.quote(str(run))}\n")
    init.chmod(0o755)


def kernel_args(kernel: UmlKernel, init: Path, mem: str) -> list[str]:
    return [
        str(kernel.binary), f"mem={mem}",
        "rootfstype=hostfs", "rootflags=/", "rw", f"init={init}",
        "quiet", "loglevel=0",  # only the command's output reaches the caller
        "ubd0=/dev/null",       # no block device (else: "Failed to initialize ubd device 0")
        "con=null", "con0=null,fd:1", "con1=null,fd:2",
    ]


def run_in_guest(kernel: UmlKernel, argv: Sequence[str], *, timeout: float | None = None,
                 cwd: str | None = None, channel: str = "vcan0", mem: str = "1G",
                 stdout: BinaryIO | None = None, stderr: BinaryIO | None = None) -> int:
    """Boot a guest, run ``argv`` there with ``channel`` up, return its exit status.

    The command's output goes to ``stdout``/``stderr`` (default: ours). 124 after ``timeout``
    seconds (the guest is killed), 125 if the guest never reported one.
    """
    stdout = stdout or sys.stdout.buffer
    stderr = stderr or sys.stderr.buffer
    try:
        out_is_tty = os.isatty(stdout.fileno())
    except (OSError, ValueError, io.UnsupportedOperation):
        out_is_tty = False
    run = Path(tempfile.mkdtemp(prefix="enps-vcan-"))
    try:
        _write_run_files(run, kernel, argv, cwd or os.getcwd(), channel, out_is_tty)
        uml = subprocess.Popen(kernel_args(kernel, run / "init", mem), stdin=subprocess.DEVNULL,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True, cwd=run)
        pumps = [threading.Thread(target=_pump, args=(uml.stdout, stdout)),
                 threading.Thread(target=_pump, args=(uml.stderr, stderr))]
        for pump in pumps:
            pump.start()
        try:
            uml.wait(timeout)
        except subprocess.TimeoutExpired:
            _kill_group(uml)
            stderr.write(f"tools/vcan: timed out after {timeout:g} s; the guest was killed\n"
                         .encode())
            return TIMED_OUT
        except KeyboardInterrupt:
            _kill_group(uml)
            return 130
        finally:
            _kill_group(uml)  # UML's helper processes, if any outlived the kernel
            for pump in pumps:
                pump.join(5)
        try:
            return int((run / "rc").read_text())
        except (OSError, ValueError):
            stderr.write(f"tools/vcan: the guest ended without an exit status "
                         f"(linux.uml exit {uml.returncode})\n".encode())
            return NO_STATUS
    finally:
        shutil.rmtree(run, ignore_errors=True)


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()


def probe(kernel: UmlKernel) -> str | None:
    """None if a guest boots and shows vcan0 within 60 s, else what it printed instead."""
    started = time.monotonic()
    output = io.BytesIO()
    status = run_in_guest(kernel, ["ip", "link", "show", "vcan0"], timeout=60, cwd="/",
                          stdout=output, stderr=output)
    if status == 0:
        return None
    tail = output.getvalue().decode(errors="replace").strip().splitlines()[-5:]
    return (f"exit {status} after {time.monotonic() - started:.1f} s: "
            + (" | ".join(tail) or "no output"))
