"""The bench shaft: both rotors and the coupling on one rigid shaft (eq. 34 with friction).

Jb·dω/dt = T − TL − f·ω with Jb = J_pmsm + J_dc + J_coupling and f the sum of both machines'
viscous friction. Integrated exactly for torques held over each substep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.config import param

__all__ = ["ShaftParams", "Shaft"]


@dataclass(frozen=True)
class ShaftParams:
    j_coupling: float = param(0.0005, unit="kg·m²", ge=0, le=10.0,
                              doc="coupling + hubs inertia; at most a rotor's bound")


class Shaft:
    """Exact ZOH integration of Jb·dω/dt = T − TL − f·ω, compiled for a substep ``h``."""

    def __init__(self, jb: float, f: float, h: float):
        if jb <= 0:
            raise ValueError("bench inertia must be positive")
        self.jb, self.f, self.h = jb, f, h
        if f > 0:
            self.a = math.exp(-f * h / jb)
            self.b = (1.0 - self.a) / f                 # ω gain per N·m
            self.c = (h - jb / f * (1.0 - self.a)) / f  # angle gain per N·m
            self.d = jb / f * (1.0 - self.a)            # angle gain per rad/s
        else:
            self.a, self.b, self.c, self.d = 1.0, h / jb, h * h / (2 * jb), h

    def step(self, omega: float, theta: float, torque: float) -> tuple[float, float]:
        """One substep with the net torque T − TL held: (ω, θ) at its end."""
        return (self.a * omega + self.b * torque, theta + self.d * omega + self.c * torque)

    def run(self, omega: float, theta: float, net_torques) -> tuple[float, float]:
        """Substeps, one per net torque T − TL (held over the substep)."""
        a, b, c, d = self.a, self.b, self.c, self.d
        for net in net_torques:
            theta += d * omega + c * net
            omega = a * omega + b * net
        return omega, theta
