"""SIGINT and SIGTERM as the host's tick inputs, the one way ``hil run`` and ``hil sil`` take
them: the first asks the host to ramp down to SAFE, a second to stop at once. A handler only
queues an input; :meth:`HostTick.step` takes the queue at the next tick boundary, so the stop is
recorded and replays at the tick it acted on."""

from __future__ import annotations

import signal

from hil.host import inputs as tick_inputs
from hil.host.inputs import Input


class OperatorSignals:
    """A context that installs the handlers (and restores the previous ones on exit)."""

    def __init__(self):
        self.count = 0
        self._pending: list[Input] = []
        self._previous: dict = {}

    def __enter__(self) -> "OperatorSignals":
        self._previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)

    def _on_signal(self, signum, frame) -> None:
        self.count += 1
        name = signal.Signals(signum).name
        # a second signal: the operator will not wait for the ramp
        self._pending.append(tick_inputs.stop(name) if self.count == 1 else tick_inputs.stop_now(name))

    def add(self, i: Input) -> None:
        """Queue an input of the runtime's own (a failure it saw) for the next tick."""
        self._pending.append(i)

    def take(self) -> tuple[Input, ...]:
        """This tick's inputs; a signal arriving meanwhile lands in the new list: next tick's."""
        if not self._pending:
            return ()
        taken, self._pending = self._pending, []
        return tuple(taken)
