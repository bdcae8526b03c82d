"""What enters the host tick besides frames: a tick's inputs (an operator's stop, its
escalation, a failure the runtime saw, the run's end), each given to :meth:`HostTick.step` at
the tick it acts on and recorded there, so that a replay gives them back at the same ticks
(docs/design/replay.md). Nothing else changes the host's state from outside.

The operator console (hil.console) adds its kinds: ESTOP, manual throttle, live parameters,
fault injection and markers, each with the ``name`` and ``value`` it carries.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from hil.errors import ConfigError
from hil.host.reasons import Reason


class Kind(Enum):
    STOP = "stop"            # ramp down to SAFE (SIGINT/SIGTERM, or a failure that may ramp)
    STOP_NOW = "stop now"    # the operator insists (a second signal): disable at once, SAFE
    FAIL = "fail"            # FAULT at once, ESTOP: the bus failed, the run was aborted
    LEAVE = "leave"          # the run ends after this tick: last a disabled command (and ESTOP
                             # SHUTDOWN if the run failed), whatever the mode
    # the operator console's (hil.console)
    ESTOP = "estop"          # disable at once and send ESTOP OPERATOR: SAFE
    THROTTLE = "throttle"    # value: the shaft reference, rpm; None gives it back to the cycle
    PARAM = "param"          # name: a live parameter of the host profile's console.live; value
    PHASE = "phase"          # name "open"/"close", value the phase (1-5): emulator only
    FTC = "ftc"              # value 1/0: fault-tolerant references on/off
    MARK = "mark"            # text: the operator's note


OPERATOR_KINDS = frozenset((Kind.ESTOP, Kind.THROTTLE, Kind.PARAM, Kind.PHASE, Kind.FTC, Kind.MARK))


@dataclass(frozen=True)
class Input:
    kind: Kind
    reason: Reason
    text: str = ""           # for people: the signal's name, the error's message
    name: str = ""           # what an operator's input acts on (a live parameter, open/close)
    value: float | None = None

    def record(self, tick: int) -> dict:
        r = {"tick": tick, "kind": self.kind.value, "reason": self.reason.name, "text": self.text}
        if self.name:
            r["name"] = self.name
        if self.value is not None:
            r["value"] = self.value
        return r


def stop(source: str) -> Input:
    """An operator's stop from ``source`` (a signal's name)."""
    return Input(Kind.STOP, Reason.OPERATOR_STOP, source)


def stop_now(source: str) -> Input:
    return Input(Kind.STOP_NOW, Reason.OPERATOR_STOP, f"{source} (again): stop at once")


LEAVE = Input(Kind.LEAVE, Reason.NONE)


def records(inputs: list[tuple[int, Input]]) -> list[dict]:
    """The manifest's ``inputs``: one record per input, in the order step() took them."""
    return [i.record(k) for k, i in inputs]


def from_records(items, where: str = "manifest") -> dict[int, tuple[Input, ...]]:
    """tick → that tick's inputs, from the manifest's ``inputs``.

    :raises ConfigError: a record that is not one of :func:`records`
    """
    out: dict[int, tuple[Input, ...]] = {}
    for n, r in enumerate(items or ()):
        try:
            tick = r["tick"]
            name, value = r.get("name", ""), r.get("value")
            if not isinstance(tick, int) or isinstance(tick, bool) or tick < 0 \
                    or not isinstance(r["text"], str) or not isinstance(name, str) \
                    or not (value is None or type(value) in (int, float)):
                raise ValueError
            inp = Input(Kind(r["kind"]), Reason[r["reason"]], r["text"], name,
                        None if value is None else float(value))
        except (TypeError, KeyError, ValueError):
            raise ConfigError(where, f"inputs[{n}]", f"not a tick input: {r!r}") from None
        out[tick] = out.get(tick, ()) + (inp,)
    return out
