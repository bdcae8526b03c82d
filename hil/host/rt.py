"""Ask Linux for what a real-time loop needs, report what was granted, and give it back.

``request_realtime`` asks for each item on its own and never raises for a refusal: a laptop
without root still runs, and the end-of-run report says what it lacked. The measured effect of
each item on this project's machines is in docs/design/realtime.md, "Real-time grants".

Everything here applies to the *calling thread* (Linux scheduling policy and affinity are per
thread; threads started afterwards inherit them), except ``mlockall``, the garbage collector
and the DMA-latency request, which are per process.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import gc
import os
from dataclasses import dataclass, field

__all__ = ["Grants", "request_realtime", "release", "running_fifo"]

# <sys/mman.h>
_MCL_CURRENT, _MCL_FUTURE = 1, 2
# <linux/prctl.h>
_PR_SET_TIMERSLACK, _PR_GET_TIMERSLACK = 29, 30
_DMA_LATENCY_PATH = "/dev/cpu_dma_latency"
_NOT_NEEDED = "n/a under SCHED_FIFO"

_libc = None


def _c_library():
    global _libc
    if _libc is None:
        _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    return _libc


def running_fifo() -> bool:
    """True when the calling thread runs under a real-time policy (SCHED_FIFO or SCHED_RR)."""
    try:
        return os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR)
    except (AttributeError, OSError):
        return False


def _why(exc: OSError) -> str:
    if exc.errno in (errno.EPERM, errno.EACCES):
        return "permission denied"
    if exc.errno in (errno.ENOSYS, errno.EOPNOTSUPP):
        return "unsupported"
    return os.strerror(exc.errno) if exc.errno else str(exc)


class _Undo:
    """What ``release`` must restore; mutable so a second ``release`` is a no-op."""

    def __init__(self) -> None:
        self.policy: tuple[int, int] | None = None  # (policy, priority) before
        self.affinity: set[int] | None = None
        self.munlock = False
        self.gc_was_enabled: bool | None = None
        self.unfreeze = False
        self.timer_slack_ns: int | None = None
        self.dma_fd: int | None = None
        self.released = False


@dataclass(frozen=True)
class Grants:
    """What ``request_realtime`` obtained. Each ``*_why`` is empty when granted or not asked.

    ``str(grants)`` is one line for the run report.
    """

    fifo: bool
    priority: int | None
    cpu: int | None
    memory_locked: bool
    gc_frozen: bool
    timer_slack_ns: int | None
    dma_latency: bool
    fifo_why: str = ""
    cpu_why: str = ""
    memory_why: str = ""
    timer_slack_why: str = ""
    dma_latency_why: str = ""
    _undo: _Undo = field(default_factory=_Undo, repr=False, compare=False)

    def line(self) -> str:
        def item(name: str, ok: bool, why: str, what: str = "") -> str:
            if why == _NOT_NEEDED:
                return f"{name} {why}"
            if ok:
                return f"{name}{' ' + what if what else ''} yes"
            return f"{name} no ({why})" if why else f"{name} not asked"

        parts = [
            item("SCHED_FIFO", self.fifo, self.fifo_why, str(self.priority or "")),
            item("cpu", self.cpu is not None, self.cpu_why, str(self.cpu)),
            item("mlockall", self.memory_locked, self.memory_why),
            "gc frozen+disabled" if self.gc_frozen else "gc on",
            item("timer slack", self.timer_slack_ns is not None, self.timer_slack_why,
                 f"{self.timer_slack_ns} ns"),
            item("cpu_dma_latency=0", self.dma_latency, self.dma_latency_why),
        ]
        return "realtime: " + "; ".join(parts)

    def __str__(self) -> str:
        return self.line()


def request_realtime(priority: int = 80, cpu: int | None = None, lock_memory: bool = True,
                     dma_latency: bool = False, timer_slack_ns: int = 1) -> Grants:
    """Ask for real-time treatment of the calling thread and report what was granted.

    :param priority: SCHED_FIFO priority, 1..99; 0 skips SCHED_FIFO.
    :param cpu: CPU to pin the thread to, or None to leave the affinity alone.
    :param lock_memory: ``mlockall(MCL_CURRENT | MCL_FUTURE)`` so no page fault stalls a tick.
    :param dma_latency: hold ``/dev/cpu_dma_latency`` open with 0 written (no deep C-states;
        needs root, makes idle CPUs poll; cyclictest does this by default).
    :param timer_slack_ns: ``PR_SET_TIMERSLACK`` applied when SCHED_FIFO is *not* granted
        (real-time threads have no slack); 0 leaves the slack alone.
    :raises ValueError: priority outside 0..99, negative cpu or timer slack.

    The garbage collector is always frozen and disabled (a collection costs 0.6-4 ms here).
    Calling it twice is safe; ``release`` the results in reverse order.
    """
    if not 0 <= priority <= 99:
        raise ValueError(f"priority must be 0..99 (0: no SCHED_FIFO), got {priority}")
    if cpu is not None and cpu < 0:
        raise ValueError(f"cpu must be >= 0, got {cpu}")
    if timer_slack_ns < 0:
        raise ValueError(f"timer_slack_ns must be >= 0, got {timer_slack_ns}")
    undo = _Undo()
    got: dict[str, object] = {}

    # Scheduler first: it decides whether timer slack matters.
    fifo, fifo_why = False, ""
    if priority:
        try:
            before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            undo.policy, fifo = before, True
        except AttributeError:
            fifo_why = "unsupported"
        except OSError as exc:
            fifo_why = _why(exc)
    got.update(fifo=fifo, fifo_why=fifo_why, priority=priority if fifo else None)

    pinned, cpu_why = None, ""
    if cpu is not None:
        try:
            before_cpus = os.sched_getaffinity(0)
            if cpu not in before_cpus:
                cpu_why = f"cpu {cpu} not in allowed set {sorted(before_cpus)}"
            else:
                os.sched_setaffinity(0, {cpu})
                undo.affinity, pinned = before_cpus, cpu
        except AttributeError:
            cpu_why = "unsupported"
        except OSError as exc:
            cpu_why = _why(exc)
    got.update(cpu=pinned, cpu_why=cpu_why)

    locked, memory_why = False, ""
    if lock_memory:
        try:
            libc = _c_library()
            if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
                locked = undo.munlock = True
            else:
                memory_why = _why(OSError(ctypes.get_errno(), ""))
        except (OSError, AttributeError):
            memory_why = "unsupported"
    got.update(memory_locked=locked, memory_why=memory_why)

    # Frozen objects are never scanned again; disabled means no collection starts mid-tick.
    undo.gc_was_enabled = gc.isenabled()
    undo.unfreeze = gc.get_freeze_count() == 0  # leave an outer freeze to its owner
    gc.collect()
    gc.freeze()
    gc.disable()
    got["gc_frozen"] = True

    slack, slack_why = None, ""
    if timer_slack_ns and not (fifo or running_fifo()):
        try:
            libc = _c_library()
            before_slack = libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)
            if libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(timer_slack_ns), 0, 0, 0) == 0:
                undo.timer_slack_ns, slack = before_slack, timer_slack_ns
            else:
                slack_why = _why(OSError(ctypes.get_errno(), ""))
        except (OSError, AttributeError):
            slack_why = "unsupported"
    elif timer_slack_ns:
        slack_why = _NOT_NEEDED
    got.update(timer_slack_ns=slack, timer_slack_why=slack_why)

    dma, dma_why = False, ""
    if dma_latency:
        try:
            fd = os.open(_DMA_LATENCY_PATH, os.O_RDWR)
            try:
                os.write(fd, (0).to_bytes(4, "little"))  # a binary s32, as cyclictest writes it
            except OSError:
                os.close(fd)
                raise
            undo.dma_fd, dma = fd, True
        except FileNotFoundError:
            dma_why = "unsupported"
        except OSError as exc:
            dma_why = _why(exc)
    got.update(dma_latency=dma, dma_latency_why=dma_why)

    return Grants(_undo=undo, **got)  # type: ignore[arg-type]


def release(grants: Grants) -> None:
    """Undo what ``grants`` obtained: scheduler, affinity, memory lock, gc, slack, DMA request.

    Safe to call twice (the second call does nothing).
    """
    undo = grants._undo
    if undo.released:
        return
    undo.released = True
    if undo.dma_fd is not None:
        os.close(undo.dma_fd)  # closing the file drops the PM QoS request
        undo.dma_fd = None
    if undo.timer_slack_ns is not None:
        _c_library().prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(undo.timer_slack_ns), 0, 0, 0)
    if undo.unfreeze:
        gc.unfreeze()
    if undo.gc_was_enabled:
        gc.enable()
    if undo.munlock:
        _c_library().munlockall()
    if undo.affinity is not None:
        try:
            os.sched_setaffinity(0, undo.affinity)
        except OSError:
            pass  # a CPU went offline meanwhile: nothing better to do
    if undo.policy is not None:
        policy, prio = undo.policy
        try:
            os.sched_setscheduler(0, policy, os.sched_param(prio))
        except OSError:
            pass  # dropping from SCHED_FIFO is always allowed; back to RR may not be
