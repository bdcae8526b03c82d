"""The bench emulator as a process on a CAN bus (``hil bench``).

It blocks on the bus, answers each frame through :class:`~hil.bench.emulator.Emulator` and
keeps its own tick clock (monotonic, period dt) for injected delays and the command watchdog;
the model itself advances once per HOST_CMD, in step with the host. A scenario given to the
process is timed from the first enabled HOST_CMD (the host's cycle starts about then).
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass

import can

from hil.bench.emulator import Emulator
from hil.scenario import NO_FAULTS, Scenario


@dataclass
class BenchRunStats:
    received: int = 0
    sent: int = 0
    send_errors: int = 0
    ticks: int = 0
    reason: str = ""
    failed: bool = False


def serve(emulator: Emulator, bus: can.BusABC, dt: float, scenario: Scenario = NO_FAULTS,
          watchdog_ticks: int | None = 20, idle_exit_s: float | None = None,
          duration_s: float | None = None, stop_event: threading.Event | None = None) -> BenchRunStats:
    """Serve the bus until SIGINT/SIGTERM (main thread), ``stop_event``, ``idle_exit_s``
    without frames, or ``duration_s``. ``watchdog_ticks`` None: no command watchdog."""
    stats = BenchRunStats()
    stop: list[str] = []
    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous = {s: signal.signal(s, lambda signum, _: stop.append(signal.Signals(signum).name))
                    for s in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.monotonic()
    last_rx = t0
    start_tick: int | None = None
    next_event = 0
    events = scenario.events
    try:
        while not stop:
            if stop_event is not None and stop_event.is_set():
                stop.append("stopped")
                break
            try:
                msg = bus.recv(timeout=dt)
            except can.CanError as exc:  # the interface went away: torque off, say why, leave
                tick = int((time.monotonic() - t0) / dt)
                emulator.torque_off(tick, f"bus error: {exc}")
                stats.reason = f"bus error: {exc}"
                stats.failed = True
                break
            now = time.monotonic()
            tick = int((now - t0) / dt)
            out = []
            if msg is not None:
                stats.received += 1
                last_rx = now
                out = emulator.handle(msg, tick)
                cmd = emulator.node.command
                if start_tick is None and cmd is not None and cmd.drive_enable:
                    start_tick = tick
            out += emulator.release(tick)
            if start_tick is not None:
                while next_event < len(events) and events[next_event].t <= (tick - start_tick) * dt:
                    _apply(emulator, scenario, events[next_event], tick)
                    next_event += 1
            for m in out:
                try:
                    bus.send(m)
                    stats.sent += 1
                except can.CanError:
                    stats.send_errors += 1
            if watchdog_ticks is not None:
                emulator.watchdog(tick, watchdog_ticks)
            stats.ticks = tick
            if idle_exit_s is not None and now - last_rx > idle_exit_s:
                stats.reason = f"no frame for {idle_exit_s:g} s"
                break
            if duration_s is not None and now - t0 > duration_s:
                stats.reason = f"duration {duration_s:g} s reached"
                break
        if stop and not stats.reason:
            stats.reason = stop[0]
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    return stats


def poll(emulator: Emulator, bus: can.BusABC, tick: int) -> int:
    """Answer everything waiting on ``bus`` without blocking: the emulator as an in-process peer
    of a host in the same thread (``hil demo`` on a virtual bus). Returns the frames sent."""
    out = []
    while (msg := bus.recv(timeout=0.0)) is not None:
        out += emulator.handle(msg, tick)
    out += emulator.release(tick)
    for m in out:
        bus.send(m)
    return len(out)


def _apply(emulator: Emulator, scenario: Scenario, e, tick: int) -> None:
    if e.open_phases or e.close_phases:
        emulator.open_mask = scenario.open_mask_at(e.t)
        emulator.counts.log.append((tick, f"scenario: open-phase mask {emulator.open_mask:05b}"))
    elif e.comm is not None:
        emulator.faults.arm(e.comm, e.target, e.value, e.duration, tick)
        emulator.counts.log.append((tick, f"scenario: {e.comm} on {e.target}"))
