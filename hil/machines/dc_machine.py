"""The DC load machine with its armature-current control and 4-quadrant H-bridge (§V, Fig. 18).

Separately (or permanent-magnet) excited DC machine, motor convention:
La·dia/dt = va − Ra·ia − kΦ·ω, Tdc = kΦ·ia. It brakes the bench shaft, so the load torque
is TL = −kΦ·ia: a braking load has a negative armature current, as in the paper's Fig. 22.

Control: ia_ref = −TL_ref/kΦ (clamped to the current limit), PI with back-EMF feed-forward,
gains by pole-zero cancellation (kp = ωc·La, ki = ωc·Ra: first-order closed loop of bandwidth
ωc). The H-bridge is averaged: va = d·Udc with d ∈ [−1, 1], so |va| ≤ Udc; the DC-bus current
is i_dc = d·ia and the bus receives −Udc·i_dc = −va·ia (regenerative layout: the braking energy
goes back to the bus, counted in ``energy_returned``).

Exact discretisation of the armature (ZOH of va and of the back-EMF over a substep).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from hil.config import param
from hil.machines.pi import PIGains, pi_step

__all__ = ["DCMachineParams", "LoadMode", "LoadState", "DCLoadModel"]


@dataclass(frozen=True)
class DCMachineParams:
    """A ~400 W DC machine and its drive (the paper gives none; values chosen, see bench.yaml)."""

    ra: float = param(1.0, unit="ohm", ge=1e-3, le=100.0,
                      doc="armature resistance; 1 mohm-100 ohm: DC machines of 10 W-100 kW")
    la: float = param(5.0e-3, unit="H", ge=1e-6, le=1.0,
                      doc="armature inductance; 1 µH-1 H: DC machines of 10 W-100 kW")
    kphi: float = param(0.458, unit="V·s/rad", ge=1e-3, le=100.0,
                        doc="EMF/torque constant (48 V at 1000 rpm); 100: 10 kV at 1000 rpm")
    j: float = param(0.005, unit="kg·m²", ge=1e-5, le=10.0,
                     doc="armature inertia; 10⁻⁵-10 kg·m²: armatures of 10 W-100 kW")
    f: float = param(0.002, unit="N·m·s/rad", ge=0, le=10.0,
                     doc="viscous friction; 10: a 100 kW machine losing it all at 1000 rpm")
    udc: float = param(80.0, unit="V", ge=5.0, le=1500.0,
                       doc="H-bridge DC-bus voltage; up to the 1.5 kV low-voltage DC limit")
    i_max: float = param(10.0, unit="A", ge=0.1, le=1000.0,
                         doc="armature current limit; 0.1-1000 A: drives of 10 W-100 kW")
    current_bandwidth_hz: float = param(400.0, unit="Hz", ge=1.0, le=5000.0,
                                        doc="current-loop bandwidth; at most half the 10 kHz lowest sub-rate")

    @property
    def torque_max(self) -> float:
        """The largest load torque the current limit allows, N·m."""
        return self.kphi * self.i_max


class LoadMode(IntEnum):
    """The DC-load controller's state as it reports it."""

    OFF = 0   # bridge off, no current
    RUN = 1   # following TL_ref


@dataclass(frozen=True)
class LoadState:
    ia: float = 0.0               # armature current, A
    integral: float = 0.0         # current PI integrator, V
    va: float = 0.0               # armature voltage over the last substep, V
    mode: LoadMode = LoadMode.OFF
    energy_returned: float = 0.0  # energy given back to the DC bus, J


class DCLoadModel:
    """DC machine + H-bridge + current loop, compiled once for a substep ``h``."""

    def __init__(self, p: DCMachineParams, h: float, substeps: int):
        self.p, self.h, self.n = p, h, substeps
        self.a = math.exp(-p.ra * h / p.la)
        self.b = (1.0 - self.a) / p.ra
        wc = 2.0 * math.pi * p.current_bandwidth_hz
        self.gains = PIGains(kp=wc * p.la, ki=wc * p.ra, limit=p.udc)

    def reset(self) -> LoadState:
        return LoadState()

    def tick(self, x: LoadState, tl_ref: float, enable: bool, omega: float
             ) -> tuple[LoadState, tuple[float, ...]]:
        """One host tick; ``omega`` is the tick-mean shaft speed. Returns the load torque TL
        at the end of each substep (positive brakes the shaft)."""
        p, h, n = self.p, self.h, self.n
        if not enable:
            # bridge off: the current dies through the diodes within a few La/Ra (5 ms),
            # taken as immediate while kΦ·ω < Udc
            return LoadState(energy_returned=x.energy_returned), (0.0,) * n
        i_ref = max(-p.i_max, min(p.i_max, -tl_ref / p.kphi))
        emf = p.kphi * omega
        a, b, g, kphi = self.a, self.b, self.gains, p.kphi
        ia, integ, energy = x.ia, x.integral, 0.0
        tl = []
        va = 0.0
        for _ in range(n):
            va, integ = pi_step(g, integ, i_ref - ia, h, emf)
            ia_new = a * ia + b * (va - emf)
            energy += va * 0.5 * (ia + ia_new)
            ia = ia_new
            tl.append(-kphi * ia)
        return (LoadState(ia=ia, integral=integ, va=va, mode=LoadMode.RUN,
                          energy_returned=x.energy_returned - energy * h), tuple(tl))
