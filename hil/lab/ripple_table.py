"""Torque ripple of the bench drive, healthy and with open phases, as a markdown table
(docs/measurements/torque-ripple.md).

At rated speed, steady state, torque mode on an ideal dynamometer (constant speed), averaged
VSI unless said. Reconfigured cases run at the torque the eq. 32 references give at the current
limit (the derating).
Usage: python -m hil.lab.ripple_table [--profile profiles/bench.yaml] [--switching]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from hil.bench.model import BenchModel
from hil.bench.profile import load_bench
from hil.machines.ripple import torque_ripple


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default=None)
    ap.add_argument("--switching", action="store_true", help="add the switching-VSI rows")
    args = ap.parse_args(argv)
    p = load_bench(args.profile)
    bench = BenchModel(p, 1e-3)
    d = bench.drive
    m = p.pmsm
    w, tn = m.omega_rated, m.torque_rated
    rows = [("healthy", 0, False, tn, d)]
    for mask, name in ((1, "phase 1 open"), (5, "phases 1, 3 open")):
        rows.append((f"{name}, healthy strategy", mask, False, tn, d))
        rows.append((f"{name}, reconfigured (eq. 32)", mask, True, d.t_cap[mask], d))
    if args.switching:
        ps = dataclasses.replace(p, drive=dataclasses.replace(p.drive, vsi="switching"))
        ds = BenchModel(ps, 1e-3).drive
        rows.append(("healthy, switching VSI 10 kHz", 0, False, tn, ds))
        rows.append(("phase 1 open, reconfigured, switching VSI", 1, True, d.t_cap[1], ds))
    print(f"rated speed {p.pmsm.n_rated_rpm:.0f} rpm, rated torque {tn:.3f} N·m, "
          f"current limit {p.drive.i_max:g} A, sub-rate {bench.sub_rate_hz:.0f} Hz\n")
    print("| case | Tref (N·m) | Tref / rated | mean T (N·m) | mean error | ripple p-p/mean "
          "| peak phase current (A) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, mask, ftc, tref, drive in rows:
        r = torque_ripple(drive, tref, w, mask, ftc)
        print(f"| {name} | {tref:.3f} | {tref / tn:.1%} | {r.mean:.3f} | "
              f"{(r.mean - tref) / tref:+.2%} | {r.ripple:.2%} | {r.peak_current:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
