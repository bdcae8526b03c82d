"""The emulation law: scaling factor k, the DC-load torque reference of eq. 39, dω/dt estimators
and the guard that keeps the reference inside what the bench can take.

Full-scale shaft (eq. 33):       Jt·dω/dt = T − Qp
Bench shaft (eq. 34):            Jb·dω/dt = Tr − TL,   Tr = k·T
Load reference (eq. 39):         TL = k·Qp − (Jb − k·Jt)·dω/dt

With the exact dω/dt the bench shaft then obeys k·Jt·dω/dt = Tr − k·Qp, i.e. it turns exactly as
the full-scale shaft would at the same speed (eq. 35–38). On a real bench dω/dt must be
estimated, and two estimators are offered:

* ``derivative``: a first-order filtered derivative of the measured shaft speed. It lags by the
  filter time constant and amplifies speed noise, but uses only the speed.
* ``model``: the full-scale shaft equation itself, dω/dt = (Tr/k − Qp)/Jt, from the measured motor
  torque. No differentiation, but it feeds the motor torque back into the load torque with the
  gain (Jb − k·Jt)/(k·Jt): for Jb > 2·k·Jt that loop gain exceeds one and, with the bus delay, it
  can destabilise a speed-controlled bench.

Either way the guard clamps TL to the bench rating and its slew rate, and counts the ticks on
which it acted, so a run says when (and how often) the emulation was not exact.

Friction. The paper's eq. 33/34 leave out viscous friction. Ours keep it on both shafts
(Jt·dω/dt = T − Qp − ft·ω, Jb·dω/dt = Tr − TL − fb·ω), and the load reference takes both terms
so that the bench motor still delivers exactly k·T:

    TL = k·(Qp + ft·ω) − fb·ω − (Jb − k·Jt)·dω/dt

With ft = fb = 0 this is eq. 39. On the bench of Table II the two machines' friction is ~0.4 N·m
at 850 rpm, 13 % of the rated torque: left out, the motor would carry it on top of k·T.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

from hil.config import param

Estimator = Literal["derivative", "model"]


def scaling_factor(bench_rated_power: float, full_scale_rated_power: float) -> float:
    """k = P_bench / P_full-scale (§V.A): bench torque Tr = k·T at the same shaft speed."""
    if not (bench_rated_power > 0 and full_scale_rated_power > 0):
        raise ValueError("rated powers must be positive")
    return bench_rated_power / full_scale_rated_power


def load_torque_reference(k: float, qp: float, jb: float, jt: float, domega_dt: float,
                          omega: float = 0.0, ft: float = 0.0, fb: float = 0.0) -> float:
    """Eq. 39, with the shafts' viscous friction: TL = k·(Qp + ft·ω) − fb·ω − (Jb − k·Jt)·dω/dt."""
    return k * (qp + ft * omega) - fb * omega - (jb - k * jt) * domega_dt


@dataclass(frozen=True)
class EmulationParams:
    k: float = param(unit="1", gt=0, doc="power scaling factor P_bench/P_full-scale")
    jb: float = param(unit="kg·m²", gt=0, doc="bench rotating inertia (both machines + coupling)")
    jt: float = param(unit="kg·m²", gt=0, doc="full-scale rotating inertia")
    tl_max: float = param(unit="N·m", gt=0, doc="bench load rating |TL| ≤ tl_max")
    tl_rate_max: float = param(unit="N·m/s", gt=0, doc="slew-rate limit of TL")
    ft: float = param(0.0, unit="N·m·s/rad", ge=0, doc="full-scale shaft viscous friction")
    fb: float = param(0.0, unit="N·m·s/rad", ge=0, doc="bench shaft viscous friction")
    estimator: Estimator = param("model", doc="dω/dt estimator: derivative or model")
    derivative_tau: float = param(0.005, unit="s", gt=0, doc="filter time constant of the derivative estimator")


class EmulationState(NamedTuple):
    """The emulation between two ticks (immutable; a new one every tick)."""
    omega_prev: float = 0.0       # last measured speed (derivative estimator)
    domega_dt: float = 0.0        # last estimate
    tl: float = 0.0               # last TL reference sent
    wanted: float = 0.0           # what eq. 39 asked for before the guard (the supervisor checks it)
    guard_ticks: int = 0          # ticks on which the guard changed the reference
    primed: bool = False          # the derivative estimator has seen one sample


def estimate_domega_dt(p: EmulationParams, s: EmulationState, dt: float, omega: float,
                       qp: float, motor_torque: float) -> float:
    """dω/dt by the configured estimator (motor_torque is the measured bench motor torque Tr)."""
    if p.estimator == "model":
        return (motor_torque / p.k - qp - p.ft * omega) / p.jt
    if not s.primed:
        return 0.0
    # filtered derivative s/(τs + 1), discretised by backward Euler
    a = dt / (p.derivative_tau + dt)
    return s.domega_dt + a * ((omega - s.omega_prev) / dt - s.domega_dt)


def emulation_step(p: EmulationParams, s: EmulationState, dt: float, omega: float, qp: float,
                   motor_torque: float) -> tuple[EmulationState, float, bool]:
    """One tick: (new state, guarded TL reference, guard acted)."""
    domega = estimate_domega_dt(p, s, dt, omega, qp, motor_torque)
    wanted = load_torque_reference(p.k, qp, p.jb, p.jt, domega, omega, p.ft, p.fb)
    step = p.tl_rate_max * dt
    tl = min(max(wanted, s.tl - step, -p.tl_max), s.tl + step, p.tl_max)
    # the guard acted: the reference differs from what eq. 39 wanted by more than rounding
    # (the equality first: inf == inf)
    acted = tl != wanted and not abs(tl - wanted) <= 1e-12
    # positional (omega_prev, domega_dt, tl, wanted, guard_ticks, primed): built every tick
    state = EmulationState(omega, domega, tl, wanted, s.guard_ticks + acted, True)
    return state, tl, acted
