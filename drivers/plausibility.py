"""Plausibility of feedback values: what a bench can physically report.

The E2E checks (CRC-8, alive counter, tick echo) take a random payload about once in 10^6; a
babbling node at full bus load sends thousands a second. What a controller reports is also
bounded by its machine's physics, and a random payload rarely is: the shaft speed cannot change
faster than the torques over the inertia allow, a winding does not heat by degrees in a
millisecond, a DC machine's torque is kΦ times its current. The rules below say so, in SI and in
the domain names of :mod:`enps_drivers.mapping` (``"drive.speed"``, ``"load.i_a"``); the host derives
their numbers from the bench profile (drivers know no physics), and
:class:`enps_drivers.host.HostDrivers` compiles them onto the DBC signals, adding the wire's
resolution, so that a value the bench can report is never refused for its quantisation:

- :class:`Bound` ``|v| <= limit``                          (+ half a step of the signal)
- :class:`Step` ``|v - v_last| <= per_tick * (n + 1)``     (+ one step), where v_last is the
  value of the stream's last good frame and n the ticks between the commands the two frames
  answer (ticks between the frames for a stream without an echo); the +1 covers a
  controller that samples anywhere within the tick it answers
- :class:`Proportional` ``|v - gain * of| <= tol``        (+ one step of each), both values of
  the same frame

A frame breaking one is ``IMPLAUSIBLE_VALUE`` (enps_drivers.receiver); like an implausible echo, it
is not believed to come from the controller and leaves the counter reference alone.
"""

from __future__ import annotations

from typing import NamedTuple


class Bound(NamedTuple):
    value: str            # "controller.domain", e.g. "load.i_a"
    limit: float          # SI


class Step(NamedTuple):
    value: str
    per_tick: float       # SI per tick


class Proportional(NamedTuple):
    value: str
    of: str               # another value of the same frame
    gain: float           # v ≈ gain · of
    tol: float            # SI, in v's unit


Rule = Bound | Step | Proportional


class Compiled(NamedTuple):
    """One frame's rules on its DBC values (DBC units): (signal, limit), (signal, per_tick,
    slack), (signal, of_signal, gain, tol)."""
    bounds: tuple[tuple[str, float], ...]
    steps: tuple[tuple[str, float, float], ...]
    ratios: tuple[tuple[str, str, float, float], ...]


def plausible(rules: Compiled, values, last, n: int | None) -> bool:
    """Whether ``values`` (DBC units) keep ``rules``, given the last good ``last`` values of the
    stream (None: none yet) ``n`` commands (or ticks) before."""
    for signal, limit in rules.bounds:
        if abs(values[signal]) > limit:
            return False
    if last is not None and n is not None:
        for signal, per_tick, slack in rules.steps:
            if abs(values[signal] - last[signal]) > per_tick * (abs(n) + 1) + slack:
                return False
    for signal, of, gain, tol in rules.ratios:
        if abs(values[signal] - gain * values[of]) > tol:
            return False
    return True
