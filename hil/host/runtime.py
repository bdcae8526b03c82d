"""The real-time host: the host tick on a deterministic-rate schedule over a CAN bus.

Each tick: wait for the absolute deadline → drain the bus without blocking (bounded) →
:meth:`HostTick.step` → send the commands → record what was drained and sent. Recording last
keeps it off the command's latency (``response``: wake-up → commands on the bus); the tick's
compute time, which the scheduler measures, still counts it. The tick index the
host tick sees counts the ticks executed: after a stall the emulated world resumes where it
paused rather than jumping, and the deadlines skipped are counted and reported (the scheduler
keeps the wall-clock index honest).

Whatever ends the run — the cycle, SIGINT/SIGTERM, a lost controller, a bus error, an exception —
the last frames on the bus are a disabled HOST_CMD (and an ESTOP if the run failed), and the
recording is flushed and closed.

What the runtime learns outside the bus (a signal, a recording or bus failure, the end of the
run) reaches the host only as a tick input (hil.host.inputs) of the next tick it steps, which
the host keeps for the manifest: a replay gives each back at its tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import can

from hil.errors import BusError
from hil.host import inputs as tick_inputs
from hil.host.checkpoint import CheckpointWriter
from hil.host.inputs import Input, Kind
from hil.host.reasons import Reason
from hil.host.rt import Grants, release, request_realtime
from hil.host.scheduler import Scheduler
from hil.host.signals import OperatorSignals
from hil.host.timing import Series
from hil.host.tick import HOST_COLUMNS, HostTick
from hil.manifest import trace_record
from hil.record import CsvStream, FrameRecorder

MAX_DRAIN = 64          # frames drained per tick at most: a babbling node cannot stall the tick
BACKLOG_MAX = 10_000    # frames drained before the first tick at most
TAIL_TICKS = 20         # disabled commands sent after SAFE/FAULT before leaving
BUS_ERRORS_TO_TRIP = 3  # consecutive send/receive failures that end the run
TIMING_COLUMNS = ("tick", "deadline_k", "lateness_us", "response_us", "compute_us")


@dataclass
class RunCounts:
    ticks: int = 0
    drained: int = 0
    drain_limited: int = 0     # ticks that hit MAX_DRAIN
    filtered: int = 0          # frames the bus's software receive filter rejected
    sent: int = 0
    send_errors: int = 0
    recv_errors: int = 0


@dataclass
class RunResult:
    host: HostTick
    counts: RunCounts
    scheduler: Scheduler
    grants: Grants
    response: Series
    error: str = ""
    trace: dict | None = None     # what the frames file holds (manifest's ``trace``), once closed
    checkpoints: dict | None = None   # the manifest's ``checkpoints`` (hil.host.checkpoint)


class HostRuntime:
    def __init__(self, host: HostTick, bus: can.BusABC, out: Path, frames_format: str = "blf",
                 realtime: bool = True, cpu: int | None = None, dma_latency: bool = False,
                 status=None, peer=None, console=None, checkpoint_every: int | None = None):
        self.host, self.bus, self.out = host, bus, out
        self.frames_path = out / f"frames.{frames_format}"
        self.realtime, self.cpu, self.dma_latency = realtime, cpu, dma_latency
        self.status = status          # callable(host, counts, n) every ~0.25 s, or None
        self.peer = peer              # callable(n) after each tick's sends: an in-process bus peer
        self.console = console        # hil.console.link.HostLink: operator inputs and snapshots
        # ticks between checkpoints beside the frames (None: the host profile's)
        self.checkpoint_every = host.s.checkpoint_every if checkpoint_every is None \
            else checkpoint_every
        self.counts = RunCounts()
        self.signals = OperatorSignals()   # the next tick's inputs: signals, failures seen

    def run(self) -> RunResult:
        host, bus, counts = self.host, self.bus, self.counts
        grants = request_realtime(cpu=self.cpu, dma_latency=self.dma_latency) if self.realtime \
            else request_realtime(priority=0, lock_memory=False)
        sched = Scheduler(1.0 / host.s.dt, fifo=grants.fifo)
        self.response = response = Series()   # wake-up → the tick's commands on the bus
        self.signals.__enter__()
        error = ""
        # a recording that fails (disk full) must not end the run with torque on the shaft:
        # its streams stop writing and the host ramps down to SAFE, saying why
        recorder = _Guarded(FrameRecorder(self.frames_path), self._record_failed)
        signals_csv = _Guarded(CsvStream(self.out / "signals.csv", HOST_COLUMNS), self._record_failed)
        timing_csv = _Guarded(CsvStream(self.out / "timing.csv", TIMING_COLUMNS, fmt="%.1f"),
                              self._record_failed)
        checkpoints = CheckpointWriter(self.out, self.checkpoint_every, recorder.stream)
        flush_every = host.s.flush_every
        status_every = max(1, int(0.25 / host.s.dt))
        n = 0
        done_at = None
        console = self.console
        compute_us = 0.0
        if console is not None:
            console.start(host.s.dt)
        try:
            # what waits on the bus before the first tick (a babbler's backlog since the bus
            # opened) is taken now, outside any deadline: classified as tick 0's drain would
            # (nothing can answer a command not yet sent) and recorded first, where a replay
            # puts it too. Left to tick 0, a flood's backlog cost the first 3 deadlines.
            for m in self._drain(BACKLOG_MAX):
                host.drivers.receive(m, 0)
                recorder.write(m, True)
            while True:
                k, late = sched.wait_next()
                t_wake = time.monotonic_ns()
                frames = self._drain()
                inputs = self.signals.take()
                if console is not None:       # the operator's, drained at the tick boundary
                    inputs += console.drain()
                out = host.step(n, frames, inputs)
                sent = [m for m in out.frames if self._send(m)]
                t_out = time.monotonic_ns()
                response.add(t_out - t_wake)
                # recording comes after the commands are on the bus: it costs the tick time,
                # never the command's latency. The file keeps the order: drained, then sent.
                for m in frames:
                    recorder.write(m, True)
                for m in sent:
                    recorder.write(m, False)
                if self.peer is not None:
                    self.peer(n)
                if out.row is not None:
                    signals_csv.write(out.row)
                if console is not None:     # the last tick's compute: this one's counts it
                    console.after_tick(n, host, compute_us, sched.missed, counts.drained)
                compute_us = (time.monotonic_ns() - t_wake) / 1e3
                timing_csv.write((n, k, late / 1e3, (t_out - t_wake) / 1e3, compute_us))
                n += 1
                counts.ticks = n
                if n % flush_every == 0:
                    for stream in (recorder, signals_csv, timing_csv):
                        stream.flush()
                # the state before tick n, ahead of its frames: after the commands, like recording
                if checkpoints.due(n) and not recorder.failed:
                    try:
                        checkpoints.write(n, host)
                    except OSError as exc:
                        recorder.failed = True
                        self._record_failed(exc)
                if self.status is not None and n % status_every == 0:
                    self.status(host, counts, n)
                if counts.send_errors >= BUS_ERRORS_TO_TRIP or counts.recv_errors >= BUS_ERRORS_TO_TRIP:
                    raise BusError(self._bus_error)
                if self.record_error and not self._record_stop:
                    self._record_stop = True
                    self.signals.add(Input(Kind.STOP, Reason.RECORDING_FAILED,
                                               f"recording failed: {self.record_error}"))
                if host.done:
                    done_at = n if done_at is None else done_at
                    if n - done_at >= TAIL_TICKS:
                        break
        except (BusError, OSError) as exc:  # bus gone (no ramp can reach the bench): FAULT
            if isinstance(exc, BusError):
                error, code = str(exc), Reason.BUS_FAILED
            else:
                error, code = f"recording failed: {exc}", Reason.RECORDING_FAILED
            self.signals.add(Input(Kind.FAIL, code, error))
        except BaseException as exc:
            error = f"{type(exc).__name__}: {exc}"
            self.signals.add(Input(Kind.FAIL, Reason.ABORTED, f"aborted: {error}"))
            raise
        finally:
            sched.stop()
            self._leave(n, recorder)
            self.signals.__exit__()
            for stream in (recorder, signals_csv, timing_csv, checkpoints):
                try:
                    stream.close()
                except OSError:
                    pass
            release(grants)
        if self.record_error and not error:
            error = f"recording failed: {self.record_error}"
        # a recording that failed holds less than was written to it: no size to vouch for
        trace = None if recorder.failed else trace_record(recorder.stream)
        return RunResult(host, counts, sched, grants, response, error, trace,
                         None if recorder.failed else checkpoints.record())

    # -----------------------------------------------------------------------------------------
    def _drain(self, budget: int = MAX_DRAIN) -> list:
        """Up to ``budget`` frames waiting now, the ones the receive filter rejects included.

        Not ``bus.recv(timeout=0)``: where python-can filters in software (udp_multicast,
        virtual, interfaces without hardware filters) it returns None at the first frame its
        filter rejects although more may be waiting (BusABC.recv, python-can 4.x), so a babbler
        could hold the feedback back. This is recv's own loop with a budget instead of a clock.
        """
        frames = []
        bus = self.bus
        recv = bus._recv_internal
        for _ in range(budget):
            try:
                msg, filtered = recv(timeout=0.0)
            except can.CanError as exc:
                self.counts.recv_errors += 1
                self._bus_error = f"receive failed: {exc}"
                break
            if msg is None:
                break
            if not filtered and not bus._matches_filters(msg):
                self.counts.filtered += 1
                continue
            frames.append(msg)
        else:
            self.counts.drain_limited += 1
        self.counts.drained += len(frames)
        if frames:
            self.counts.recv_errors = 0
        return frames

    def _send(self, msg: can.Message) -> bool:
        msg.timestamp = time.time()
        try:
            self.bus.send(msg)
        except can.CanError as exc:
            self.counts.send_errors += 1
            self._bus_error = f"send failed: {exc}"
            return False
        self.counts.send_errors = 0
        self.counts.sent += 1
        return True

    def _leave(self, n: int, recorder: FrameRecorder) -> None:
        """Never leave a torque command standing: the host's last tick, stepped with LEAVE
        (a disabled command, ESTOP if failed), and the same frames without it if it raises."""
        try:
            last = self.signals.take()
            if self.console is not None:
                last += self.console.drain()
            frames = self.host.step(n, (), (*last, tick_inputs.LEAVE)).frames
        except Exception:  # the host itself broke (an aborted run's exception goes on)
            drivers = self.host.drivers
            frames = [*drivers.commands(n, 0.0, 0.0, False, False, False),
                      *drivers.estops("SHUTDOWN")]
        for m in frames:
            if self._send(m):  # the bench gets its safe command even if the recording failed
                recorder.write(m, False)

    _bus_error = ""
    record_error = ""          # the first recording failure (e.g. ENOSPC), "" while all is well
    _record_stop = False

    def _record_failed(self, exc: OSError) -> None:
        if not self.record_error:
            self.record_error = str(exc)


class _Guarded:
    """A recording stream whose first OSError is reported to ``on_error`` instead of raised in
    the middle of a tick; after it the stream writes nothing more."""

    def __init__(self, stream, on_error):
        self.stream, self.on_error, self.failed = stream, on_error, False

    def _call(self, name: str, *args, **kwargs) -> None:
        if self.failed:
            return
        try:
            getattr(self.stream, name)(*args, **kwargs)
        except OSError as exc:
            self.failed = True
            self.on_error(exc)

    def write(self, *args, **kwargs) -> None:
        self._call("write", *args, **kwargs)

    def flush(self) -> None:
        self._call("flush")

    def close(self) -> None:
        try:
            self.stream.close()
        except OSError as exc:
            if not self.failed:
                self.failed = True
                self.on_error(exc)

