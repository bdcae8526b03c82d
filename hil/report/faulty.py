"""A faulty run beside the healthy one, as the paper plots them (Figs. 20–28, p.u.): shaft speed
and its reference, the motor's torque, the DC machine's armature current and its reference
(which mirrors the propeller torque); and the torque ripple before and after reconfiguration.

Bases: speed in p.u. of the full-scale rated speed, torque of the full-scale rated torque (the
emulated run's motor torque is the bench's scaled by 1/k), armature current of the current that
brakes the bench motor's rated torque (rated torque / kΦ). The armature current's reference is
the DC machine's own, −TL_ref / kΦ. The drive's torque reference is not on the bus (DRIVE_FB
carries the torque only), so the torque figures show the torque alone.

    hil report FAULTY_RUN --beside HEALTHY_RUN
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hil.figures import _mark_events, _time_axis, legend, plt
from hil.report.rundir import RunDir
from hil.session.config import session_from_manifest

RIPPLE_WINDOW_S = 1.0    # longest stretch either side of the reconfiguration
TREND_S = 0.5            # the torque's slow part, removed before the ripple is taken


def bases(run: RunDir) -> dict[str, float]:
    """p.u. bases of a run, from the profiles its manifest kept."""
    s = session_from_manifest(run.manifest, str(run.path / "manifest.json"))
    b = s.bench
    return {"speed_rpm": s.plant.propulsion.rated_speed_rpm, "torque_Nm": s.plant.rated_torque,
            "i_a_A": b.pmsm.torque_rated / b.dc_machine.kphi, "kphi": b.dc_machine.kphi,
            "bench_torque_Nm": b.pmsm.torque_rated}


def fault_times(run: RunDir) -> tuple[float | None, float | None]:
    """(first open-phase injection, first reconfiguration) in cycle seconds, from the run's
    logs: the host's events, and the emulator's detection when it reconfigured on its own."""
    dt = 1.0 / run.rate_hz if run.rate_hz else 1e-3
    host = run.fact("host_events", []) or []
    emu = run.fact("emulator_events", []) or []
    k_run = next((k for k, text in host if text.endswith("→ RUN")), 0)
    opened = next((k for k, text in host if text.startswith("inject: open-phase mask")), None)
    ftc = next((k for k, text in host if text == "fault-tolerant references on"), None)
    # the emulator's "open-phase mask 00001 detected": the first mask with a phase in it
    detected = next((k for k, text in emu if text.endswith(" detected")
                     and int(text.split()[2], 2)), None)
    ftc = detected if ftc is None else ftc
    return tuple(None if k is None else (k - k_run) * dt for k in (opened, ftc))


def ripple(t: np.ndarray, torque: np.ndarray, start: float, end: float) -> float:
    """Standard deviation of ``torque`` less its moving mean over ``TREND_S``, on [start, end)."""
    if t.size < 2:
        return math.nan
    step = float(np.median(np.diff(t)))
    n = max(1, int(round(TREND_S / step)))
    trend = np.convolve(torque, np.ones(n) / n, mode="same")
    keep = (t >= start) & (t < end) & (t >= t[0] + TREND_S / 2) & (t <= t[-1] - TREND_S / 2)
    return float(np.std((torque - trend)[keep])) if keep.sum() > 1 else math.nan


def ripple_before_after(run: RunDir) -> dict | None:
    """Torque ripple (p.u. of the bench's rated torque) between the fault and the
    reconfiguration, and over as long after it (at most ``RIPPLE_WINDOW_S``)."""
    opened, ftc = fault_times(run)
    cols = run.signals
    if opened is None or ftc is None or cols is None:
        return None
    span = min(RIPPLE_WINDOW_S, max(ftc - opened, 0.0)) or RIPPLE_WINDOW_S
    t, tq = cols["t_s"], cols["bench_torque_Nm"] / bases(run)["bench_torque_Nm"]
    return {"opened_s": opened, "reconfigured_s": ftc,
            "before": ripple(t, tq, max(opened, ftc - span), ftc),
            "after": ripple(t, tq, ftc + TREND_S, ftc + TREND_S + span)}


def _panel(ax, cols, series, scale, events, long):
    x = _time_axis(ax, cols["t_s"])
    for name, label, f in series:
        ax.plot(x, f(cols) * scale, lw=0.9, label=label)
    _mark_events(ax, events, long)
    ax.grid(alpha=0.3)
    legend(ax, cols["t_s"].size, fontsize=7)


FIGURES = (  # (stem, paper figures healthy/faulty, y label, [(label, column function)], base)
    ("speed", "Figs. 20 / 23, 26", "Speed (p.u.)",
     [("Ω", lambda c: c["omega_rpm"]), ("Ωref", lambda c: c["omega_ref_rpm"])], "speed_rpm"),
    ("torque", "Figs. 21 / 24, 27", "Torque (p.u.)",
     [("T", lambda c: c["torque_Nm"])], "torque_Nm"),
    ("armature", "Figs. 22 / 25, 28", "Armature current (p.u.)",
     [("ia", lambda c: c["i_a_A"]), ("ia ref = −TLref/kΦ", None)], "i_a_A"),
)


def beside_healthy(faulty: RunDir, healthy: RunDir, work: Path) -> list[Path]:
    """One PNG per figure: the healthy run on the left, the faulty one on the right."""
    b = bases(faulty)
    paths = []
    for stem, fig_no, ylabel, series, base in FIGURES:
        fig, axes = plt.subplots(1, 2, figsize=(11.0, 3.4), sharey=True, layout="constrained")
        for ax, run, label in ((axes[0], healthy, "healthy"), (axes[1], faulty, "faulty")):
            cols = run.signals
            full = [(name, f if f is not None else
                     (lambda c, k=b["kphi"]: -c["tl_ref_Nm"] / k)) for name, f in series]
            events = [] if run is healthy else _events(run)
            _panel(ax, cols, [(n, n, f) for n, f in full], 1.0 / b[base], events,
                   cols["t_s"].size and cols["t_s"][-1] > 2000)
            ax.set_title(f"{label} ({run.fact('scenario', '?')}) — cf. paper {fig_no}", fontsize=8)
        axes[0].set_ylabel(ylabel)
        path = work / f"fault_{stem}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def _events(run: RunDir) -> list[tuple[float, str]]:
    opened, ftc = fault_times(run)
    if opened is not None and ftc is not None and 0.0 <= ftc - opened < 1.0:
        # a drive's own detection: apart by less than a figure shows, one mark says both
        return [(opened, f"fault, reconfigured {1e3 * (ftc - opened):.0f} ms later")]
    return [(t, label) for t, label in ((opened, "fault"), (ftc, "reconfigured")) if t is not None]


def section(faulty: RunDir, healthy: RunDir, work: Path) -> str:
    """The report page's section: the figures beside the healthy run, the ripple table."""
    from hil.report import html as h

    cells = "".join(h.figure(p, f"{stem}: healthy (left) and faulty (right)")
                    for p, (stem, *_) in zip(beside_healthy(faulty, healthy, work), FIGURES))
    body = f'<div class="grid">{cells}</div>'
    r = ripple_before_after(faulty)
    if r is None:
        body += h.absent("no fault and reconfiguration in this run's logs: no ripple figures")
    else:
        body += h.table(("torque ripple, p.u. of the bench's rated torque (std less the "
                         f"{TREND_S:g} s moving mean)", "fault at, s", "reconfigured at, s",
                         "before", "after"),
                        [["", r["opened_s"], r["reconfigured_s"], r["before"], r["after"]]],
                        (False, True, True, True, True))
    body += h.note(f"beside {healthy.path}; bases: speed {bases(faulty)['speed_rpm']:g} rpm, "
                   "torque the full-scale rated torque, armature current rated torque / kΦ")
    return h.section("Beside the healthy run (cf. the paper's Figs. 20–28)", body, "faulty")
