"""Open-phase detection from the drive's own phase currents, as drive firmware does it.

An open phase carries no current while the others carry the machine's: the test compares each
phase's rms current over a window with the largest of the five. Every ``window`` ticks the
detector decides, per phase, from that window's samples (one per tick, at its end):

* phase j is open when its rms current is below ``ratio`` × the largest phase's rms;
* it decides only when the largest rms is at least ``i_min`` (at no load every phase is near
  zero and nothing can be told) and the electrical angle turned by at least π over the window
  at the window's slowest speed (a window shorter than half an electrical period can catch a
  healthy phase near its zero crossing); otherwise the last decision stands.

Why these thresholds (the defaults, for the bench of profiles/bench.yaml, 3 pole pairs):

* ``window`` 50 ticks (50 ms at 1 kHz): half an electrical period at 200 rpm, below the
  cycles' lowest running speed (250 rpm); the detection time is then at most two windows,
  100 ms (the window the phase opens in may still hold its current; the next one cannot).
* ``ratio`` 0.2: over at least half a period the mean of sin² lies within 0.5 ± 1/(2π) for
  any phase angle, so a healthy phase's rms is at least √((0.5 − 1/(2π)) / (0.5 + 1/(2π)))
  = 0.72 of the largest in a balanced machine; after a phase opens (before or after
  reconfiguration) the others carry more, not less, and the open one exactly none. 0.2 leaves
  a factor of 3 against a false trip and is still far above an open phase's zero.
* ``i_min`` 0.1 A rms, about 3 % of the rated phase rms (4.6 A peak): above what a current
  sensor's offset would give a real drive, below the cycles' lightest running load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.config import param
from hil.scenario import PHASES


@dataclass(frozen=True)
class DetectorParams:
    window: int = param(50, ge=1, unit="ticks", doc="samples per decision")
    ratio: float = param(0.2, gt=0, lt=1, doc="open below this fraction of the largest phase rms")
    i_min: float = param(0.1, gt=0, unit="A", doc="largest phase rms needed to decide")


class OpenPhaseDetector:
    """Per tick: :meth:`sample` the phase currents and the shaft speed; ``mask`` is the open
    phases detected (bit 0 = phase 1), ``detected_at`` the tick each phase was first flagged."""

    def __init__(self, pole_pairs: int, dt: float, p: DetectorParams = DetectorParams()):
        self.p = p
        # slowest shaft speed at which a window spans half an electrical period
        self.omega_min = math.pi / (pole_pairs * p.window * dt)
        self.mask = 0
        self.detected_at: dict[int, int] = {}
        self._sq = [0.0] * PHASES
        self._n = 0
        self._slowest = math.inf

    def sample(self, tick: int, currents, omega: float) -> int:
        sq = self._sq
        for j, i in enumerate(currents):
            sq[j] += i * i
        self._slowest = min(self._slowest, abs(omega))
        self._n += 1
        if self._n == self.p.window:
            self._decide(tick)
        return self.mask

    def _decide(self, tick: int) -> None:
        p, n = self.p, self._n
        rms = [math.sqrt(s / n) for s in self._sq]
        largest = max(rms)
        if largest >= p.i_min and self._slowest >= self.omega_min:
            mask = 0
            for j, r in enumerate(rms):
                if r < p.ratio * largest:
                    mask |= 1 << j
                    self.detected_at.setdefault(j + 1, tick)
            self.mask = mask
        self._sq = [0.0] * PHASES
        self._n = 0
        self._slowest = math.inf
