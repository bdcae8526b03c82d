"""Software-in-the-loop: the host tick and the bench emulator closed in one process, lockstep,
through the codec but without a bus. Each tick the host's frames are handed to the emulator,
whose answers the host drains at the next tick — the ordering of a real bus with one tick of
loop delay (more with ``extra_delay``, for the estimator-stability study)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable

from hil.bench.emulator import Emulator
from hil.host.inputs import Input
from hil.host.signals import OperatorSignals
from hil.host.tick import HOST_COLUMNS, HostTick
from hil.record import FrameRecorder
from hil.results import SignalTable

# after SAFE/FAULT the host keeps sending its disabled command a little, like the runtime does
TAIL_TICKS = 5


@dataclass
class SilResult:
    signals: SignalTable
    ticks: int
    host: HostTick
    emulator: Emulator


def run_sil(host: HostTick, emulator: Emulator, max_ticks: int, extra_delay: int = 0,
            recorder: FrameRecorder | None = None,
            progress: Callable[[float], None] | None = None,
            inputs: dict[int, tuple[Input, ...]] | None = None,
            signals: OperatorSignals | None = None, console=None,
            pace: Callable[[], object] | None = None, checkpoints=None) -> SilResult:
    """Step host and emulator until the host is SAFE/FAULT (or ``max_ticks``); ``inputs``:
    tick → the host's inputs at that tick (an operator's stop, scripted); ``signals``: the
    operator's SIGINT/SIGTERM, taken at each tick boundary as ``hil run`` takes them; ``pace``
    waits for each tick's deadline (real time, for the console); ``console``
    (hil.console.link.HostLink) adds the operator's inputs at each tick and gets the snapshots;
    ``checkpoints`` (hil.host.checkpoint.CheckpointWriter) saves the host before the ticks
    it is due at, ahead of their frames in the recording."""
    every = host.s.signals_every
    table = SignalTable(HOST_COLUMNS, max_ticks // every + 2)
    in_flight: deque[list] = deque([[]] * extra_delay)   # feedback on its way to the host
    to_host: list = []
    done_at = None
    k = 0
    dt = host.s.dt
    for k in range(max_ticks):
        if checkpoints is not None and checkpoints.due(k):
            checkpoints.write(k, host)
        if recorder is not None:
            for m in to_host:
                m.timestamp = k * dt
                recorder.write(m, is_rx=True)
        if pace is not None:
            pace()
        now = inputs.get(k, ()) if inputs else ()
        if signals is not None:
            now = (*now, *signals.take())
        if console is not None:
            now += console.drain()
        out = host.step(k, to_host, now)
        if console is not None:
            console.after_tick(k, host, 0.0, 0, 0)
        if out.row is not None:
            table.append(out.row)
            if progress is not None and k % (every * 500) == 0:
                progress(out.row[0])
        answers = []
        for m in out.frames:
            if recorder is not None:
                m.timestamp = k * dt
                recorder.write(m, is_rx=False)
            answers += emulator.handle(m, k)
        answers += emulator.release(k)
        in_flight.append(answers)
        to_host = in_flight.popleft()
        if host.done:
            done_at = k if done_at is None else done_at
            if k - done_at >= TAIL_TICKS:
                break
    return SilResult(table, k + 1, host, emulator)
