"""The torque of the healthy strategy with open phases, for the mechanical mode (no substeps).

Before reconfiguration the drive keeps its healthy d–q loops with a phase (or two) open: the
currents cannot follow and the torque ripples at harmonics of the electrical angle θ (paper
Figs. 23–25), with a shape that depends on the speed (the loops reject slow ripple better) and,
while no PI or VSI limit is reached, scales with the torque reference (the loop is linear at a
fixed speed). So the electrical drive is run once per open-phase mask, in torque mode at fixed
speeds on a grid, and its torque fitted as

    T / Tref = a0 + Σ_h (a_h·cos hθ + b_h·sin hθ),   h = 1..HARMONICS;

the mechanical mode interpolates the coefficients linearly in |ω| (clamped to the grid) and
gives the shaft their mean over the tick. Not modelled: the limits (a large torque at high speed
saturates the VSI and lowers the mean torque; at low speed the current limit does), and reverse
rotation (|ω| is used). The difference from the electrical mode is measured by
``python -m hil.lab.bench_kernel`` and stated in docs/kernel.md.
"""

from __future__ import annotations

import bisect
import cmath
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["SPEED_GRID", "HARMONICS", "RippleTable", "fit_ripple"]

SPEED_GRID = (0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 1.0, 1.2)   # × rated speed
HARMONICS = 6


@dataclass(frozen=True)
class RippleTable:
    """Fitted coefficients (a0, a1, b1, …, aH, bH) of T/Tref at each grid speed (rad/s)."""

    speeds: tuple[float, ...]
    coef: tuple[tuple[float, ...], ...]

    def at(self, omega: float) -> list[float]:
        """The coefficients at speed ``omega`` (linear in |ω|, clamped to the grid)."""
        w, sp = abs(omega), self.speeds
        if w <= sp[0]:
            return list(self.coef[0])
        if w >= sp[-1]:
            return list(self.coef[-1])
        j = bisect.bisect_right(sp, w)
        f = (w - sp[j - 1]) / (sp[j] - sp[j - 1])
        return [a + f * (b - a) for a, b in zip(self.coef[j - 1], self.coef[j])]

    @staticmethod
    def shape(c: list[float], theta: float) -> float:
        """T/Tref at electrical angle ``theta``: a_h·cos hθ + b_h·sin hθ = Re((a_h − j·b_h)·zʰ)
        with z = e^{jθ}."""
        z = cmath.exp(1j * theta)
        zh, out = 1.0, c[0]
        for h in range(1, HARMONICS + 1):
            zh *= z
            out += (complex(c[2 * h - 1], -c[2 * h]) * zh).real
        return out

    @staticmethod
    def mean(c: list[float], th0: float, th1: float) -> float:
        """The mean of T/Tref over electrical angles th0 → th1 (the angle swept in a tick):
        per harmonic (a_h·Δsin hθ − b_h·Δcos hθ)/(h·Δθ) = Re((a_h − j·b_h)·Δzʰ/j)/(h·Δθ)."""
        d = th1 - th0
        if abs(d) < 1e-9:
            return RippleTable.shape(c, 0.5 * (th0 + th1))
        z0, z1 = cmath.exp(1j * th0), cmath.exp(1j * th1)
        p0 = p1 = 1.0
        out = c[0]
        for h in range(1, HARMONICS + 1):
            p0 *= z0
            p1 *= z1
            out += (complex(c[2 * h - 1], -c[2 * h]) * (p1 - p0) * -1j).real / (h * d)
        return out


def fit_ripple(samples: Callable[[float], tuple[np.ndarray, np.ndarray]], t_cal: float,
               omega_rated: float) -> RippleTable:
    """Fit the table from ``samples(omega) -> (θ electrical, torque)`` of the electrical drive
    run in torque mode at ``t_cal`` and constant ``omega`` (whole electrical periods)."""
    coef = []
    speeds = tuple(f * omega_rated for f in SPEED_GRID)
    for w in speeds:
        theta, torque = samples(w)
        cols = [np.ones_like(theta)]
        for h in range(1, HARMONICS + 1):
            cols += [np.cos(h * theta), np.sin(h * theta)]
        sol, *_ = np.linalg.lstsq(np.column_stack(cols), np.asarray(torque) / t_cal, rcond=None)
        coef.append(tuple(float(v) for v in sol))
    return RippleTable(speeds, tuple(coef))
