"""Which dω/dt estimator for eq. 39: the loop-delay study (docs/studies/estimator.md).

Two views of the same loop, side by side:

* simulated: ``hil sil``'s lockstep loop (host tick + bench emulator through the codec) on a
  navigation cycle for each estimator × total loop delay (1 tick inherent to the
  command-synchronous bus + ``extra_delay``) × fault scenario; the bench shaft speed against the
  full-scale reference, the tick-to-tick TL oscillation and the guard's activity, classified
  stable / marginal / unstable by :func:`verdict`;
* analytic: the same loop linearised per tick (:func:`loop_matrix`, written from the timing
  described below, not from the simulation code) and the largest closed-loop pole magnitude for
  each delay, plus the inertia ratio Jb/(k·Jt) at which the poles leave the unit circle — how far
  the bench is from instability, not only whether it is stable.

Timing of the lockstep loop (hil/session/lockstep.py, hil/bench/emulator.py), per tick k: the emulator answers
HOST_CMD k with what it measured before stepping (ω_k and the torque T_{k−1} of the previous
step), then steps ω_k → ω_{k+1} under TL_k. That answer reaches the host at tick k+1+N (N extra
ticks), so TL_k is computed from ω_{k−1−N} and T_{k−2−N}. The bench's own speed PI sees ω_k
without delay (it runs on the drive).

Linearised loop (perturbations around an operating point, guard inactive):
  bench    ω_{k+1} = a·ω_k + b·(T_k − TL_k),  a = e^(−fb·dt/Jb), b = (1 − a)/fb   (exact ZOH)
  drive    I_{k+1} = I_k − ki·dt·ω_k,  T_k = −kp·ω_k + I_{k+1}                    (pi_step order)
  host     TL_k = k·(q' + ft)·ω_m − fb·ω_m − (Jb − k·Jt)·D_k,  ω_m = ω_{k−1−N}
           model:      D_k = (T_m/k − (q' + ft)·ω_m)/Jt,  T_m = T_{k−2−N}
           derivative: D_k = D_{k−1} + α·((ω_m − ω_m,prev)/dt − D_{k−1}),  α = dt/(τ + dt)
with q' = ∂Qp/∂ω at the operating point. For the model form T_m enters TL with the gain
−(Jb − k·Jt)/(k·Jt); for the derivative form the bench gets the virtual inertia (k·Jt − Jb)
through the delayed, filtered derivative — an inner loop of gain (k·Jt − Jb)/Jb that becomes
unstable with delay when k·Jt > 2·Jb.

Usage: python -m hil.lab.estimator_study [--cycle maneuver_120s] [--json FILE] (the analytic view);
the simulated view is a study file: hil sweep profiles/studies/estimator.yaml (and estimator-stress.yaml).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np

from hil.bench.emulator import Emulator
from hil.bench.model import BenchModel
from hil.compare import compare, reference_run
from hil.host.tick import HostTick
from hil.ship.plant import ShipPlant
from hil.session.config import Session, open_session
from hil.session.lockstep import run_sil
from hil.sweep.point import verdict as point_verdict
from hil.units import rpm_to_rad_s

ESTIMATORS = ("model", "derivative")
DELAYS = (1, 2, 3, 4, 5)                       # total loop delay, ticks (extra_delay + 1)



# ---------------------------------------------------------------------------------------------
# analytic view
@dataclasses.dataclass(frozen=True)
class LoopParams:
    """The numbers of the linearised loop (SI, per tick ``dt``)."""
    dt: float
    k: float
    jb: float
    jt: float
    fb: float
    ft: float
    kp: float               # bench drive speed PI
    ki: float
    tau: float              # derivative estimator filter
    dqp_domega: float = 0.0  # ∂Qp/∂ω at the operating point (full scale)

    @property
    def inertia_ratio(self) -> float:
        """Jb/(k·Jt): 1 is a bench that needs no emulated inertia at all."""
        return self.jb / (self.k * self.jt)

    def with_ratio(self, ratio: float) -> "LoopParams":
        """The same bench emulating a full-scale inertia that gives ``ratio``."""
        return dataclasses.replace(self, jt=self.jb / (self.k * ratio))


def loop_matrix(p: LoopParams, estimator: str, delay_ticks: int) -> np.ndarray:
    """State matrix of the linearised lockstep loop (module docstring), one tick per step.

    State: ω_k, I_k, ω_{k−1..k−d} (speeds in flight), T_{k−1..k−1−d} (torques in flight),
    the derivative estimator's previous sample and output. d = ``delay_ticks`` ≥ 1.
    """
    if delay_ticks < 1:
        raise ValueError("the lockstep loop has at least one tick of delay")
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}")
    d = delay_ticks
    i_w, i_i, i_wh, i_th = 0, 1, 2, 2 + d
    i_wp, i_d = i_th + d + 1, i_th + d + 2
    n = i_d + 1
    a = math.exp(-p.fb * p.dt / p.jb)
    b = (1.0 - a) / p.fb if p.fb > 0 else p.dt / p.jb
    alpha = p.dt / (p.tau + p.dt)
    q = p.dqp_domega + p.ft

    def step(z: np.ndarray) -> np.ndarray:
        w, integ = z[i_w], z[i_i]
        w_hist, t_hist = z[i_wh:i_wh + d], z[i_th:i_th + d + 1]
        w_m, t_m = w_hist[d - 1], t_hist[d]
        if estimator == "model":
            dw = (t_m / p.k - q * w_m) / p.jt
        else:
            dw = z[i_d] + alpha * ((w_m - z[i_wp]) / p.dt - z[i_d])
        tl = p.k * q * w_m - p.fb * w_m - (p.jb - p.k * p.jt) * dw
        integ_next = integ - p.ki * p.dt * w
        torque = -p.kp * w + integ_next
        out = np.zeros(n)
        out[i_w] = a * w + b * (torque - tl)
        out[i_i] = integ_next
        out[i_wh] = w
        out[i_wh + 1:i_wh + d] = w_hist[:d - 1]
        out[i_th] = torque
        out[i_th + 1:i_th + d + 1] = t_hist[:d]
        out[i_wp] = w_m
        out[i_d] = dw
        return out

    return np.column_stack([step(e) for e in np.eye(n)])


def pole_radius(p: LoopParams, estimator: str, delay_ticks: int) -> float:
    """Largest closed-loop pole magnitude (per tick); < 1 is stable."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_matrix(p, estimator, delay_ticks)))))


def dominant_pole_hz(p: LoopParams, estimator: str, delay_ticks: int) -> float:
    """Frequency of the largest-magnitude pole (Hz): the mode that grows when it is unstable."""
    ev = np.linalg.eigvals(loop_matrix(p, estimator, delay_ticks))
    z = ev[int(np.argmax(np.abs(ev)))]
    return abs(float(np.angle(z))) / (2 * math.pi * p.dt)


def critical_ratio(p: LoopParams, estimator: str, delay_ticks: int) -> float | None:
    """The inertia ratio Jb/(k·Jt) at which the loop becomes unstable, by bisection (varying
    the full-scale Jt with the bench fixed): above it for ``model`` (a light ship on a heavy
    bench), below it for ``derivative`` (a heavy ship). None if none in [0.01, 1000]."""
    lo, hi = (p.inertia_ratio, 1000.0) if estimator == "model" else (0.01, p.inertia_ratio)
    unstable = lambda r: pole_radius(p.with_ratio(r), estimator, delay_ticks) >= 1.0  # noqa: E731
    if unstable(p.inertia_ratio):
        return p.inertia_ratio
    edge = hi if estimator == "model" else lo
    if not unstable(edge):
        return None
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if unstable(mid) == (estimator == "model"):
            hi = mid
        else:
            lo = mid
    return math.sqrt(lo * hi)


def loop_params(session: Session, operating_rpm: float = 850.0) -> LoopParams:
    """The linearised loop's numbers from a session's profiles; ∂Qp/∂ω at ``operating_rpm``
    with the ship at rest (the steepest propeller curve of the cycle)."""
    e = session.settings.emulation
    drive = BenchModel(session.bench, session.settings.dt).drive
    w = rpm_to_rad_s(operating_rpm)
    h = 1e-3 * w
    dqp = (session.plant.forces(w + h, 0.0)[1] - session.plant.forces(w - h, 0.0)[1]) / (2 * h)
    return LoopParams(dt=session.settings.dt, k=e.k, jb=e.jb, jt=e.jt, fb=e.fb, ft=e.ft,
                      kp=drive.speed_kp, ki=drive.speed_ki, tau=e.derivative_tau,
                      dqp_domega=dqp)


# ---------------------------------------------------------------------------------------------
# simulated view
def study_session(session: Session, estimator: str, extra_delay: int,
                  jt: float | None = None) -> Session:
    """The session for one case: the estimator, per-tick signals (for ΔTL), a link timeout
    above the injected delay (so the study measures the estimator, not the watchdog) and,
    optionally, another full-scale inertia (ship and emulation law both)."""
    s = session.settings
    sup = dataclasses.replace(s.supervisor,
                              link_timeout_ticks=max(s.supervisor.link_timeout_ticks, extra_delay + 3))
    emu = dataclasses.replace(s.emulation, estimator=estimator)
    plant = session.plant
    if jt is not None:
        prof = plant.profile
        prof = dataclasses.replace(prof, propulsion=dataclasses.replace(prof.propulsion, Jt=jt))
        plant = ShipPlant(prof)
        emu = dataclasses.replace(emu, jt=jt)
    settings = dataclasses.replace(s, emulation=emu, supervisor=sup, signals_every=1)
    return dataclasses.replace(session, settings=settings, plant=plant)


def run_case(session: Session, extra_delay: int, duration: float | None = None) -> dict:
    """One lockstep SIL run and its figures of merit."""
    settings = session.settings
    host = HostTick(settings, session.plant, session.cycle, session.scenario, duration=duration)
    emulator = Emulator(session.bench, settings.dt, accept_bench_ctrl=True)
    t0 = time.perf_counter()
    result = run_sil(host, emulator, int((host.duration + 30.0) / settings.dt),
                     extra_delay=extra_delay)
    wall = time.perf_counter() - t0
    cols = result.signals.as_dict()
    running = cols["mode"] == 2   # RUN
    run = {name: v[running] for name, v in cols.items()}
    ref = reference_run(session.plant, session.cycle, settings, session.bench).as_dict()
    cmp = compare(ref, run, session.plant.propulsion.rated_speed_rpm, t_end=host.duration)
    tl = run["tl_ref_Nm"]
    dtl = np.diff(tl)
    n_run = int(running.sum())
    peak_hz = None
    if dtl.size > 64:
        spec = np.abs(np.fft.rfft(dtl - dtl.mean()))
        freqs = np.fft.rfftfreq(dtl.size, settings.dt)
        peak_hz = float(freqs[1 + int(np.argmax(spec[1:]))])
    return {
        "ticks": result.ticks, "run_ticks": n_run, "wall_s": wall,
        "final_mode": host.mode.name, "failed": bool(host.failed), "reason": host.reason,
        "speed_max_pct": cmp["speed_max_diff_pct_rated"],
        "speed_rms_pct": cmp["speed_rms_diff_pct_rated"],
        "completed": bool(run["t_s"].size and run["t_s"].max() >= host.duration - 0.01),
        "dtl_rms_Nm": float(np.sqrt(np.mean(dtl ** 2))) if dtl.size else math.nan,
        "dtl_peak_hz": peak_hz,
        "guard_ticks": int(cols["guard"].max()) if cols["guard"].size else 0,
        "slew_per_tick_Nm": settings.emulation.tl_rate_max * settings.dt,
    }


def verdict(m: dict) -> str:
    """:func:`hil.sweep.point.verdict` of a :func:`run_case` result."""
    return point_verdict(m, failed=m["failed"], completed=m["completed"],
                         run_ticks=m["run_ticks"], slew_per_tick=m["slew_per_tick_Nm"])


# ---------------------------------------------------------------------------------------------
def analytic_table(lp: LoopParams, taus=(0.002, 0.005, 0.010, 0.020)) -> dict:
    rows = []
    for d in DELAYS:
        row = {"delay": d}
        for est in ESTIMATORS:
            row[f"{est}_radius"] = pole_radius(lp, est, d)
            row[f"{est}_critical_ratio"] = critical_ratio(lp, est, d)
        for tau in taus:
            row[f"derivative_critical_ratio_tau_{tau * 1e3:g}ms"] = critical_ratio(
                dataclasses.replace(lp, tau=tau), "derivative", d)
        rows.append(row)
    return {"params": dataclasses.asdict(lp), "inertia_ratio": lp.inertia_ratio, "rows": rows}


def _fmt(x, spec=".3f"):
    return "—" if x is None else format(x, spec)


def print_analytic(a: dict) -> None:
    print(f"analytic (linearised per tick): Jb/(k·Jt) = {a['inertia_ratio']:.3f}, model feedback "
          f"gain (Jb − k·Jt)/(k·Jt) = {a['inertia_ratio'] - 1:+.3f}, derivative inner-loop gain "
          f"(k·Jt − Jb)/Jb = {1 / a['inertia_ratio'] - 1:+.3f}")
    taus = [k for k in a["rows"][0] if k.startswith("derivative_critical_ratio_tau")]
    head = ("delay | ρ model | ρ deriv | model unstable above Jb/kJt | deriv unstable below | "
            + " | ".join("below, τ=" + k.rsplit("_", 1)[1] for k in taus))
    print(head)
    for r in a["rows"]:
        print(f"{r['delay']:5d} | {r['model_radius']:.5f} | {r['derivative_radius']:.5f} | "
              f"{_fmt(r['model_critical_ratio'], '.2f'):>27} | "
              f"{_fmt(r['derivative_critical_ratio'], '.3f'):>20} | "
              + " | ".join(f"{_fmt(r[k], '.3f'):>8}" for k in taus))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="the simulated view: hil sweep profiles/studies/estimator.yaml "
                                        "(and profiles/studies/estimator-stress.yaml)")
    ap.add_argument("--cycle", default="maneuver_120s")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    session = open_session(cycle=args.cycle, mechanical=True)
    analytic = analytic_table(loop_params(session))
    print_analytic(analytic)
    print("\nsimulated view: hil sweep profiles/studies/estimator.yaml, hil sweep profiles/studies/estimator-stress.yaml")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "date": date.today().isoformat(), "machine": platform.platform(),
            "python": platform.python_version(), "cycle": args.cycle,
            "analytic": analytic}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
