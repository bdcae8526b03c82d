"""``hil simulate``: the full-scale reference simulation of §IV."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hil.cli import number
from hil.config import build
from hil.simulate import SimOptions


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate",
        description="Simulate the full-scale ship, propeller and speed-controlled shaft over a "
                    "navigation cycle; write signals.csv, paper-style figures and summary.json.",
        epilog="example: hil simulate --cycle danish_seine --out runs/simulate",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ship", default="ship", help="ship profile (name or YAML path; default: ship)")
    p.add_argument("--cycle", default="danish_seine", help="navigation cycle (default: danish_seine)")
    p.add_argument("--out", type=Path, default=None, help="run directory (default: runs/simulate-CYCLE)")
    p.add_argument("--dt", type=number(like=(SimOptions, "dt")), default=SimOptions.dt,
                   help="integration step, s (1 ms to 0.1 s)")
    p.add_argument("--torque-loop", choices=("ideal", "first_order"), default="ideal")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=run)


def run(args) -> int:
    from hil.cycles import load_cycle
    from hil.progress import progress_bar
    from hil.report import write_report
    from hil.results import run_directory, write_json
    from hil.ship.plant import load_plant
    from hil.simulate import simulate

    plant = load_plant(args.ship)
    cycle = load_cycle(args.cycle, max_speed=plant.max_speed)
    opts = build(SimOptions, {"dt": args.dt, "torque_loop": args.torque_loop}, "command line")
    out = args.out or Path("runs") / f"simulate-{cycle.name}"
    run_directory(out)
    t0 = time.perf_counter()
    with progress_bar(f"simulate {cycle.name}", cycle.duration) as update:
        table = simulate(plant, cycle, opts, progress=update)
    wall = time.perf_counter() - t0
    table.write_csv(out / "signals.csv")
    summary = summarize(plant, cycle, table, wall)
    write_json(out / "summary.json", summary)
    if not args.no_figures:
        write_figures(plant, table, out)
        write_report(out, reference=False)
    print(f"simulated {cycle.duration:,.0f} s of {cycle.name} in {wall:.1f} s "
          f"({summary['real_time_factor']:,.0f}× real time) → {out}")
    p = summary["peaks"]
    print(f"peaks: shaft {p['omega_rpm']:.0f} rpm, ship {p['vs_kt']:.2f} kt, Qp {p['qp_Nm']:.0f} N·m, "
          f"Tp {p['tp_N']:.0f} N, Rt {p['rt_N']:.0f} N, Pe {p['pe_W']:.3g} W, Pa {p['pa_W']:.3g} W")
    return 0


def summarize(plant, cycle, table, wall: float) -> dict:
    peaks = table.peaks()
    return {
        "command": "simulate",
        "cycle": cycle.name,
        "duration_s": cycle.duration,
        "wall_time_s": wall,
        "real_time_factor": cycle.duration / wall if wall > 0 else None,
        "peaks": peaks,
        "pe_over_pa_at_peak_pe": _ratio_at_peak_pe(table),
    }


def _ratio_at_peak_pe(table) -> float:
    """ηg = Pe/Pa where Pe peaks: the steady top of the cycle, not a transient."""
    i = int(abs(table["pe_W"]).argmax())
    pa = table["pa_W"][i]
    return float(table["pe_W"][i] / pa) if pa else float("nan")


def write_figures(plant, table, out: Path) -> None:
    from hil.figures import resistance_figure, time_figures
    from hil.ship.curves import resistance_table

    time_figures(table.as_dict(), out, torque_base=plant.rated_torque, title="simulate")
    curve = resistance_table(plant.profile.hull, max_kt=12.0, step_kt=0.1)
    resistance_figure(curve["speed_kt"], curve["rt_N"], out / "fig04_resistance.png")
