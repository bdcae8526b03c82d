"""``hil propeller``: the open-water curves KT, KQ, η0 of the ship's screw (paper Fig. 3)."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from hil.cli import number, plot_file
from hil.config import build
from hil.ship.propeller import PropellerParams


def add_parser(sub) -> None:
    p = sub.add_parser(
        "propeller",
        description="Print J,KT,KQ,eta0 of the ship profile's Wageningen B-series propeller "
                    "from J = 0 to the zero-thrust J; --z/--pd/--ae override the profile.",
        epilog="example: hil propeller --pd 1.0 --plot fig3.png > open_water.csv",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ship", default="ship", metavar="FILE",
                   help="ship profile (name or YAML path; default: profiles/ship.yaml)")
    p.add_argument("--z", type=number(like=(PropellerParams, "Z")), help="number of blades Z (2-7)")
    p.add_argument("--pd", type=number(like=(PropellerParams, "pd")), help="pitch ratio P/D (0.5-1.4)")
    p.add_argument("--ae", type=number(like=(PropellerParams, "ae_a0")),
                   help="blade area ratio Ae/A0 (0.3-1.05)")
    # 10 000 J values resolve the curves far finer than the polynomials' 4 digits
    p.add_argument("--points", type=number(int, ge=2, le=10_000), default=51,
                   help="number of J values (default 51, at most 10 000)")
    p.add_argument("--plot", type=plot_file, metavar="FILE",
                   help="also draw the curves to this image file (.png, .svg, .pdf, ...)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hil.ship.curves import open_water_table
    from hil.ship.profile import load_ship

    prop = load_ship(args.ship).propeller
    overrides = {k: v for k, v in (("Z", args.z), ("pd", args.pd), ("ae_a0", args.ae))
                 if v is not None}
    if overrides:  # range-checked like the profile; errors name "command line" and the key
        fields = {f.name: getattr(prop, f.name) for f in dataclasses.fields(prop) if f.init}
        prop = build(PropellerParams, fields | overrides, "command line")
    table = open_water_table(prop, args.points)
    out = sys.stdout
    out.write("J,KT,KQ,eta0\n")
    for row in zip(table["J"], table["KT"], table["KQ"], table["eta0"]):
        out.write("{:.4f},{:.6f},{:.7f},{:.5f}\n".format(*row))
    if args.plot:
        _plot(prop, table, args.plot)
    return 0


def _plot(prop: PropellerParams, table, path: str) -> None:
    from hil.figures import plt, save

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(table["J"], table["KT"], label="$K_T$")
    ax.plot(table["J"], 10 * table["KQ"], label="$10\\,K_Q$")
    ax.plot(table["J"], table["eta0"], label="$\\eta_0$")
    ax.set_xlabel("J")
    ax.set_ylabel("$K_T$, $10K_Q$, $\\eta_0$")
    ax.set_title(f"B{prop.Z}-{prop.ae_a0 * 100:.0f}, P/D {prop.pd:g} (Fig. 3)")
    ax.set_xlim(0, table["J"][-1])
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend()
    save(fig, path, dpi=120, bbox_inches="tight")
