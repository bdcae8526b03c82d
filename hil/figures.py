"""Paper-style figures (Figs. 4, 10–16, 20–28) from a run's signal columns. PNG, Agg backend."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

Columns = Mapping[str, np.ndarray]

# (file stem, paper figure, y label, [(column, legend)], scale) — the time-series figures of §IV
TIME_FIGURES = (
    ("fig10_speed", "Fig. 10", "Speed (rpm)", [("omega_rpm", "Ω"), ("omega_ref_rpm", "Ωref")], 1.0),
    ("fig11_torque", "Fig. 11", "Torque (p.u.)", [("torque_Nm", "T"), ("torque_ref_Nm", "Tref")], None),
    ("fig12_ship_speed", "Fig. 12", "Velocity (kt)", [("vs_kt", "Vs")], 1.0),
    ("fig13_propeller_torque", "Fig. 13", "Torque (N·m)", [("qp_Nm", "Qp")], 1.0),
    ("fig14_resistance_thrust", "Fig. 14", "Rt, Tp (N)", [("rt_N", "Rt"), ("tp_N", "Tp")], 1.0),
    ("fig15_pe", "Fig. 15", "Pe (W)", [("pe_W", "Pe")], 1.0),
    ("fig16_pa", "Fig. 16", "Pa (W)", [("pa_W", "Pa")], 1.0),
)


def _time_axis(ax, t: np.ndarray) -> np.ndarray:
    if t.size and t[-1] > 2000:
        ax.set_xlabel("Time (s) ×10⁴")
        return t / 1e4
    ax.set_xlabel("Time (s)")
    return t


def legend(ax, n_samples: int, **kwargs) -> None:
    """The axes' legend; placed where it hides the fewest samples only when they are few
    enough to search (matplotlib's "best" tests every one, and warns so on a whole cycle's 4.5 M)."""
    ax.legend(loc="best" if n_samples <= 100_000 else "upper right", **kwargs)


def time_figures(cols: Columns, out: Path, torque_base: float, title: str = "",
                 events: Sequence[tuple[float, str]] = ()) -> list[Path]:
    """One PNG per figure of §IV; torque in p.u. of ``torque_base`` (N·m)."""
    paths = []
    for stem, fig_no, ylabel, series, scale in TIME_FIGURES:
        fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
        x = _time_axis(ax, cols["t_s"])
        s = scale if scale is not None else 1.0 / torque_base
        for name, label in series:
            ax.plot(x, cols[name] * s, label=label, lw=1.0)
        _mark_events(ax, events, x is not cols["t_s"])
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title} — cf. paper {fig_no}" if title else f"cf. paper {fig_no}", fontsize=9)
        ax.grid(alpha=0.3)
        legend(ax, cols["t_s"].size, fontsize=8)
        path = out / f"{stem}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def save(fig, path: Path, **kwargs) -> Path:
    """Write a figure and close it; a path that cannot be written is a one-line ConfigError."""
    from hil.errors import ConfigError

    try:
        fig.savefig(path, **{"dpi": 110, **kwargs})
    except OSError as exc:
        raise ConfigError(path, None, f"cannot write the plot: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return Path(path)


def resistance_figure(speed_kt: np.ndarray, rt_n: np.ndarray, path: Path) -> Path:
    """Fig. 4: total resistance against ship speed."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    ax.plot(speed_kt, rt_n, lw=1.2)
    ax.set_xlabel("Vs (kt)")
    ax.set_ylabel("Rt (N)")
    ax.set_xlim(0, speed_kt[-1])
    ax.set_title("Total resistance — cf. paper Fig. 4", fontsize=9)
    ax.grid(alpha=0.3)
    return save(fig, path)


def overlay_figure(ref: Columns, emu: Columns, path: Path, torque_base: float,
                   events: Sequence[tuple[float, str]] = (), title: str = "") -> Path:
    """Emulated run against the full-scale reference (cf. Figs. 20–28 against 10–11)."""
    panels = (("omega_rpm", "Shaft speed (rpm)", 1.0), ("torque_Nm", "Motor torque (p.u.)", 1 / torque_base),
              ("vs_kt", "Ship speed (kt)", 1.0), ("qp_Nm", "Propeller torque (N·m)", 1.0))
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.0, 8.0), sharex=True, layout="constrained")
    for ax, (col, label, s) in zip(axes, panels):
        ax.plot(ref["t_s"], ref[col] * s, label="reference (simulate)", lw=1.4, color="0.55")
        ax.plot(emu["t_s"], emu[col] * s, label="emulated", lw=0.9, color="C0")
        if col == "omega_rpm":
            ax.plot(ref["t_s"], ref["omega_ref_rpm"], ls="--", lw=0.8, color="C3", label="Ωref")
        _mark_events(ax, events, False)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(title or "Emulated against reference", fontsize=9)
    axes[-1].set_xlabel("Time (s)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mark_events(ax, events, scaled: bool) -> None:
    for t, label in events:
        x = t / 1e4 if scaled else t
        ax.axvline(x, color="C3", lw=0.8, ls=":")
        ax.annotate(label, (x, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                    rotation=90, va="top", ha="right", color="C3")
