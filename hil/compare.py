"""Emulated run against the full-scale reference: speed and torque differences, the
figures of merit of the emulation (docs/design/architecture.md, targets)."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from hil.machines.pi import PIGains
from hil.simulate import SimOptions, simulate
from hil.units import rpm_to_rad_s


def reference_run(plant, cycle, settings, bench_params, duration: float | None = None):
    """The full-scale reference for an emulated run: ``simulate`` under the bench drive's own
    speed PI scaled to full size (gains and torque limit / k), sampled like the run's signals,
    over the first ``duration`` seconds of the cycle (default: all of it)."""
    from hil.bench.model import BenchModel

    drive, k = BenchModel(bench_params, settings.dt).drive, settings.emulation.k
    gains = PIGains(kp=drive.speed_kp / k, ki=drive.speed_ki / k, limit=drive.t_lim_healthy / k)
    every = settings.signals_every
    return simulate(plant, cycle, SimOptions(dt=settings.dt, record_dt=settings.dt * every),
                    gains=gains, duration=duration)


def compare(ref: Mapping[str, np.ndarray], emu: Mapping[str, np.ndarray], rated_rpm: float,
            t_end: float | None = None) -> dict:
    """Speed and torque differences of ``emu`` from ``ref`` over the emulated run's times.

    The reference is interpolated onto the emulated samples. Speeds in % of ``rated_rpm``.
    """
    t = emu["t_s"]
    keep = (t >= 0) & (t <= (t_end if t_end is not None else t.max()))
    t = t[keep]
    d_speed = emu["omega_rpm"][keep] - np.interp(t, ref["t_s"], ref["omega_rpm"])
    d_qp = emu["qp_Nm"][keep] - np.interp(t, ref["t_s"], ref["qp_Nm"])
    d_vs = emu["vs_kt"][keep] - np.interp(t, ref["t_s"], ref["vs_kt"])
    i = int(np.argmax(np.abs(d_speed))) if t.size else 0
    return {
        "speed_max_diff_pct_rated": float(np.max(np.abs(d_speed)) / rated_rpm * 100) if t.size else None,
        "speed_rms_diff_pct_rated": float(np.sqrt(np.mean(d_speed ** 2)) / rated_rpm * 100) if t.size else None,
        "speed_max_diff_at_s": float(t[i]) if t.size else None,
        "qp_max_diff_Nm": float(np.max(np.abs(d_qp))) if t.size else None,
        "vs_max_diff_kt": float(np.max(np.abs(d_vs))) if t.size else None,
        "rated_speed_rad_s": rpm_to_rad_s(rated_rpm),
    }
