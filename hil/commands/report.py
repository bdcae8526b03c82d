"""``hil report``: one self-contained HTML page from a run directory."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.errors import ConfigError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "report",
        description="Write one self-contained HTML page (figures embedded, no network) from a run "
                    "directory of hil simulate, sil, run or demo: what ran and how it ended, the "
                    "paper-style figures, the emulated-vs-reference overlay, timing histograms, "
                    "frame statistics and the event log; says which files are absent.",
        epilog="example: hil report runs/sil-maneuver_120s --out sil.html",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="the run directory")
    p.add_argument("--out", type=Path, default=None, metavar="FILE.html",
                   help="where to write the page (default: RUN_DIR/report.html)")
    p.add_argument("--no-reference", action="store_true",
                   help="do not recompute the full-scale reference when the run has no "
                        "overlay figure")
    p.add_argument("--beside", type=Path, default=None, metavar="HEALTHY_RUN",
                   help="a healthy run directory: show the paper's Figs. 20-28 of this (faulty) "
                        "run beside it, in p.u., with the torque ripple before and after "
                        "reconfiguration")
    p.set_defaults(func=run)


def run(args) -> int:
    from hil.report import write_report  # matplotlib: only for a report that is written

    try:
        out = write_report(args.run_dir, args.out, reference=not args.no_reference,
                           beside=args.beside)
    except (TypeError, AttributeError, KeyError, IndexError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        # the files are JSON and CSV, but not of the shape this program writes (a value where
        # a table belongs, text where a number does); --debug shows where the page tripped
        raise ConfigError(args.run_dir, None, "summary.json or manifest.json is not one this "
                                              f"program wrote ({type(exc).__name__}: {exc})") from exc
    print(f"report of {args.run_dir} → {out} ({out.stat().st_size / 1e3:,.0f} kB)")
    return 0
