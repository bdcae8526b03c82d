"""The full-scale reference system of §IV (Fig. 9), mechanical level.

navigation cycle → speed PI (anti-windup, torque limit) → motor torque (ideal, or a first-order
torque loop) → shaft Jt·dω/dt = T − Qp − f·ω → propeller ↔ ship. Every emulated run (``sil``,
``run``) is compared against this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

from hil.config import param
from hil.cycles import Cycle
from hil.errors import HilError
from hil.machines.pi import PIGains, pi_step
from hil.ship.plant import ShipPlant
from hil.results import CORE_COLUMNS, SignalTable
from hil.units import m_s_to_kt, rad_s_to_rpm


@dataclass(frozen=True)
class SimOptions:
    dt: float = param(0.05, unit="s", ge=1e-3, le=0.1,
                      doc="integration step (peaks agree with 0.02 s to 4 digits); 1 ms is 50 times "
                          "finer and already minutes for a day-long cycle")
    record_dt: float = param(0.5, unit="s", ge=1e-3, le=60.0,
                             doc="interval between recorded samples; 1 ms-1 min")
    torque_loop: Literal["ideal", "first_order"] = param("ideal", doc="motor torque model")
    speed_bandwidth: float = param(4.0, unit="rad/s", ge=0.01, le=20.0,
                                   doc="speed-loop natural frequency; 20 rad/s keeps the loop "
                                       "stable at the coarsest step (ωn·dt < 2 at 0.1 s)")


def speed_gains(jt: float, torque_max: float, bandwidth: float) -> PIGains:
    """PI gains by pole placement on the shaft inertia: a double pole at −bandwidth
    (kp = 2·ωn·Jt, ki = ωn²·Jt), output limited to the motor's torque."""
    return PIGains(kp=2.0 * bandwidth * jt, ki=bandwidth * bandwidth * jt, limit=torque_max)


def simulate(plant: ShipPlant, cycle: Cycle, opts: SimOptions = SimOptions(),
             progress: Callable[[float], None] | None = None,
             gains: PIGains | None = None, duration: float | None = None) -> SignalTable:
    """Run the cycle; returns the recorded signals (columns :data:`CORE_COLUMNS`).

    ``gains`` replaces the speed PI designed from ``opts.speed_bandwidth``: an emulated run is
    compared against the full-scale system under the bench drive's own speed controller
    scaled by 1/k, so that the comparison shows the emulation's error, not two controllers'.
    ``duration`` (s) stops early.
    """
    prop = plant.propulsion
    if gains is None:
        gains = speed_gains(prop.Jt, prop.torque_max_Nm, opts.speed_bandwidth)
    dt = opts.dt
    steps = int(round(min(duration or cycle.duration, cycle.duration) / dt))
    every = max(1, int(round(opts.record_dt / dt)))
    table = SignalTable(CORE_COLUMNS, steps // every + 2)
    lag = math.exp(-dt / prop.torque_time_constant_s) if opts.torque_loop == "first_order" else 0.0
    jt, f = prop.Jt, prop.f
    omega = vs = integ = torque = 0.0
    forces = plant.forces
    ship_speed_step = plant.ship_speed_step
    reference = cycle.reference
    for k in range(steps + 1):
        t = k * dt
        w_ref = reference(t)
        tp, qp, rt, j = forces(omega, vs)
        t_ref, integ = pi_step(gains, integ, w_ref - omega, dt)
        # torque loop: exact discretisation of a first-order lag (ideal when lag = 0)
        torque = t_ref + (torque - t_ref) * lag
        if k % every == 0:
            table.append((t, rad_s_to_rpm(w_ref), rad_s_to_rpm(omega), t_ref, torque,
                          m_s_to_kt(vs), qp, tp, rt, rt * vs, omega * qp, j))
            if progress is not None and k % (every * 200) == 0:
                progress(t)
        omega += dt * (torque - qp - f * omega) / jt
        vs = ship_speed_step(vs, tp, rt, dt)
        if not (math.isfinite(omega) and math.isfinite(vs)):
            raise HilError(f"the full-scale model diverged at t = {t:.2f} s: a step of {dt:g} s "
                           f"is too long for a shaft of Jt {jt:g} kg·m² and a ship of "
                           f"{plant.profile.ship.mass_kg:g} kg (a smaller step, or a heavier "
                           "shaft or ship)")
    return table
