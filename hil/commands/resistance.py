"""``hil resistance``: the hull resistance curve Rt(Vs) and Pe (paper Fig. 4)."""

from __future__ import annotations

import argparse
import sys

from hil.cli import number, plot_file


def add_parser(sub) -> None:
    p = sub.add_parser(
        "resistance",
        description="Print speed_kt,rt_N,pe_W of the ship profile's hull from 0 to --max-kt.",
        epilog="example: hil resistance --max-kt 12 --plot fig4.png > resistance.csv",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ship", default="ship", metavar="FILE",
                   help="ship profile (name or YAML path; default: profiles/ship.yaml)")
    # 0.1-100 kt: a curve, up to beyond any displacement hull; a 0.001 kt step gives at most
    # 100 001 rows
    p.add_argument("--max-kt", type=number(unit="kt", ge=0.1, le=100), default=12.0,
                   help="highest speed, kt (default 12, 0.1 to 100)")
    p.add_argument("--step-kt", type=number(unit="kt", ge=0.001, le=100), default=0.5,
                   help="speed step, kt (default 0.5, at least 0.001)")
    p.add_argument("--plot", type=plot_file, metavar="FILE",
                   help="also draw Rt(Vs) to this image file (.png, .svg, .pdf, ...)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hil.ship.curves import resistance_table
    from hil.ship.profile import load_ship

    hull = load_ship(args.ship).hull
    table = resistance_table(hull, args.max_kt, args.step_kt)
    out = sys.stdout
    out.write("speed_kt,rt_N,pe_W\n")
    for row in zip(table["speed_kt"], table["rt_N"], table["pe_W"]):
        out.write("{:.2f},{:.1f},{:.0f}\n".format(*row))
    if args.plot:
        _plot(table, args.plot)
    return 0


def _plot(table, path: str) -> None:
    from hil.figures import resistance_figure

    resistance_figure(table["speed_kt"], table["rt_N"], path)
