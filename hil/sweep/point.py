"""One point of a study, run in-process: ``hil sil``'s lockstep loop or ``hil simulate``, and
its figures of merit. :func:`evaluate` is what a worker runs: it never raises, a failure is
a result (the error's type and message) so the sweep goes on."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

# verdict thresholds (docs/studies/estimator.md)
SPEED_OK_PCT = 1.0          # target: within 1 % of rated speed
SPEED_LOST_PCT = 5.0
DTL_LIMIT_FRACTION = 0.25   # ΔTL RMS as a fraction of the slew limit per tick
GUARD_LIMIT_FRACTION = 0.01  # guard acting on more than 1 % of the running ticks

#: the table's figures of merit, in its column order
FIGURES = ("speed_max_pct", "speed_rms_pct", "guard_ticks", "torque_margin_pct", "energy_J",
           "ripple_Nm", "dtl_rms_Nm", "final_mode", "verdict")


def evaluate(inputs: dict) -> dict:
    """A point's figures, or {"error": "Type: message"}."""
    try:
        run = run_sil_point if inputs["command"] == "sil" else run_simulate_point
        return run(inputs)
    except Exception as exc:  # noqa: BLE001 - any failure of one point is that point's result
        return {"error": f"{type(exc).__name__}: {exc}"}


def _session(inputs: dict):
    from hil.session.config import session_from_manifest
    return session_from_manifest(inputs, "study point")


def run_sil_point(inputs: dict) -> dict:
    """The lockstep SIL run (per-tick signals, for ΔTL and the ripple) and its figures."""
    from hil.bench.emulator import Emulator
    from hil.compare import compare, reference_run
    from hil.host.tick import HostTick
    from hil.session.lockstep import run_sil

    session = _session(inputs)
    settings = dataclasses.replace(session.settings, signals_every=1)
    host = HostTick(settings, session.plant, session.cycle, session.scenario,
                    duration=inputs["options"]["duration"], receipts=False)
    emulator = Emulator(session.bench, settings.dt, accept_bench_ctrl=True,
                        mapping=settings.mapping)
    s = settings.supervisor
    limit = (s.start_timeout_ticks + s.settle_ticks + s.arm_ticks + s.stop_timeout_ticks
             + int(host.duration / settings.dt) + 100)   # as hil sil: the run ends by itself
    result = run_sil(host, emulator, limit, extra_delay=inputs["delay"])
    cols = result.signals.as_dict()
    running = cols["mode"] == 2   # RUN
    run = {name: v[running] for name, v in cols.items()}
    ref = reference_run(session.plant, session.cycle, settings, session.bench,
                        duration=host.duration).as_dict()
    cmp = compare(ref, run, session.plant.propulsion.rated_speed_rpm, t_end=host.duration)
    n_run = int(running.sum())
    dtl = np.diff(run["tl_ref_Nm"])
    figures = {
        "speed_max_pct": cmp["speed_max_diff_pct_rated"],
        "speed_rms_pct": cmp["speed_rms_diff_pct_rated"],
        "guard_ticks": int(cols["guard"].max()) if cols["guard"].size else 0,
        # the DC load machine's headroom at the largest load torque the run asked of it
        "torque_margin_pct": _margin(run["tl_Nm"], session.bench.dc_machine.torque_max),
        # the bench motor's shaft work over the cycle
        "energy_J": _energy(run["bench_torque_Nm"], run["omega_rpm"], settings.dt),
        # tick-to-tick change of the bench motor torque: the drive's ripple (electrical model)
        "ripple_Nm": _rms(np.diff(run["bench_torque_Nm"])),
        "dtl_rms_Nm": _rms(dtl),
        "final_mode": host.mode.name,
    }
    completed = bool(run["t_s"].size and run["t_s"].max() >= host.duration - 0.01)
    figures["verdict"] = verdict(figures, failed=bool(host.failed), completed=completed,
                                 run_ticks=n_run, slew_per_tick=settings.emulation.tl_rate_max * settings.dt)
    return figures


def run_simulate_point(inputs: dict) -> dict:
    """The full-scale model alone (``hil simulate``): its speed against the cycle's command."""
    from hil.simulate import SimOptions, simulate

    session = _session(inputs)
    plant = session.plant
    opts = SimOptions()
    cols = simulate(plant, session.cycle, opts, duration=inputs["options"]["duration"]).as_dict()
    rated = plant.propulsion.rated_speed_rpm
    err = cols["omega_rpm"] - cols["omega_ref_rpm"]
    speed_max = float(np.max(np.abs(err)) / rated * 100) if err.size else None
    figures = {
        "speed_max_pct": speed_max,
        "speed_rms_pct": float(_rms(err) / rated * 100) if err.size else None,
        "guard_ticks": 0,
        "torque_margin_pct": _margin(cols["torque_Nm"], plant.propulsion.torque_max_Nm),
        "energy_J": _energy(cols["torque_Nm"], cols["omega_rpm"], opts.record_dt),
        "ripple_Nm": _rms(np.diff(cols["torque_Nm"])),
        "dtl_rms_Nm": math.nan,
        "final_mode": "COMPLETE",
    }
    figures["verdict"] = "stable" if speed_max is not None and speed_max < SPEED_LOST_PCT else "unstable"
    return figures


def verdict(m: dict, *, failed: bool, completed: bool, run_ticks: int, slew_per_tick: float) -> str:
    """stable: the run completed, the speed stayed within 1 % of rated speed of the reference,
    ΔTL RMS below a quarter of the slew limit per tick and the guard acted on < 1 % of the
    running ticks. unstable: the run failed or stopped early, the speed error reached 5 %, or
    ΔTL RMS / guard activity beyond those limits (an oscillation the guard is cutting).
    marginal: completed and bounded, but outside the 1 % speed band."""
    if failed or not completed or m["speed_max_pct"] is None:
        return "unstable"
    if (m["speed_max_pct"] >= SPEED_LOST_PCT
            or m["dtl_rms_Nm"] > DTL_LIMIT_FRACTION * slew_per_tick
            or m["guard_ticks"] > GUARD_LIMIT_FRACTION * max(1, run_ticks)):
        return "unstable"
    if m["speed_max_pct"] >= SPEED_OK_PCT:
        return "marginal"
    return "stable"


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan


def _margin(torque: np.ndarray, rating: float) -> float:
    return float((1.0 - np.max(np.abs(torque)) / rating) * 100) if torque.size else math.nan


def _energy(torque: np.ndarray, omega_rpm: np.ndarray, dt: float) -> float:
    from hil.units import rpm_to_rad_s
    return float(np.sum(torque * rpm_to_rad_s(omega_rpm)) * dt)
