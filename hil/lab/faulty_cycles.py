"""The paper's whole-cycle results (Figs. 20–28) from `hil sil` runs of the danish_seine cycle:
the healthy run (detection on: its no-false-trip run) and the faulty ones. Each faulty run's
three figures are drawn beside the healthy run's (hil.report.faulty), and the page says what
each run measured: how long it took, how it ended, how closely the shaft followed, when the
fault came and when the drive reconfigured, the torque ripple either side, the steam back's
speed under the faulty drive's torque limit and how the armature current follows the
propeller torque.

    hil sil --cycle danish_seine --scenario healthy_detected --out runs/healthy_detected
    hil sil --cycle danish_seine --scenario paper_phase_1 --out runs/paper_phase_1
    hil sil --cycle danish_seine --scenario paper_phases_1_3 --out runs/paper_phases_1_3
    .venv/bin/python -m hil.lab.faulty_cycles runs/healthy_detected runs/paper_phase_1 \\
        runs/paper_phases_1_3 [--write]
"""

from __future__ import annotations

import argparse
import math
import shlex
import shutil
import sys
from pathlib import Path

import numpy as np

from hil.errors import HilError
from hil.report.faulty import bases, beside_healthy, fault_times, ripple_before_after
from hil.report.rundir import RunDir, load_run

PAGE = Path("docs/measurements/faulty-cycles.md")
# the steam back of profiles/cycles/danish_seine.yaml at its 850 rpm (from 33,300 s to
# 44,700 s), less a minute each end for the shaft to get there
STEAM_BACK_S = (33_360.0, 44_640.0)
RUN_MODE = 2                      # hil.host.supervisor.Mode.RUN, as signals.csv writes it


def measure(run: RunDir) -> dict:
    """What one run's files say, in the units the page gives them."""
    cols, b, s = run.signals, bases(run), run.summary or {}
    running = cols["mode"] == RUN_MODE
    t = cols["t_s"][running]
    back = (t >= STEAM_BACK_S[0]) & (t < STEAM_BACK_S[1])
    omega, ref = cols["omega_rpm"][running], cols["omega_ref_rpm"][running]
    ia, qp = cols["i_a_A"][running], cols["qp_Nm"][running]
    opened, reconfigured = fault_times(run)
    r = ripple_before_after(run) or {}
    comparison = s.get("comparison") or {}
    return {
        "scenario": s.get("scenario", run.path.name),
        "ticks": s.get("ticks"), "wall_min": s.get("wall_time_s", math.nan) / 60.0,
        "factor": s.get("real_time_factor"), "end": s.get("final_mode"),
        "failed": s.get("failed"), "reason": s.get("reason") or "",
        "speed_rms_pct": comparison.get("speed_rms_diff_pct_rated"),
        "speed_max_pct": comparison.get("speed_max_diff_pct_rated"),
        "opened_s": opened, "reconfigured_s": reconfigured,
        "detection_ms": (reconfigured - opened) * 1e3 if opened is not None
        and reconfigured is not None else None,
        "ripple_before": r.get("before"), "ripple_after": r.get("after"),
        "back_rpm": float(np.mean(omega[back])) if back.any() else None,
        "back_ref_rpm": float(np.mean(ref[back])) if back.any() else None,
        "bench_torque_max": float(np.max(np.abs(cols["bench_torque_Nm"][running]))),
        "torque_max_pu": float(np.max(np.abs(cols["torque_Nm"][running]))) / b["torque_Nm"],
        # the armature current brakes what the propeller loads: −ia follows Qp
        "ia_qp_r": float(np.corrcoef(-ia, qp)[0, 1]) if ia.size > 2 else None,
        "detections": [text for _, text in s.get("emulator_events", []) if "detected" in text],
    }


def _f(x, spec: str) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def table(rows: list[dict]) -> str:
    lines = [
        ("ticks", lambda m: _f(m["ticks"], ",")),
        ("lockstep wall time, min", lambda m: _f(m["wall_min"], ".1f")),
        ("real-time factor (wall)", lambda m: _f(m["factor"], ".1f") + "×"),
        ("ended", lambda m: f"{m['end']}{' (failed)' if m['failed'] else ''}"),
        ("shaft against simulate: rms / max, % of rated speed",
         lambda m: f"{_f(m['speed_rms_pct'], '.3f')} / {_f(m['speed_max_pct'], '.3f')}"),
        ("open-phase detections", lambda m: str(len(m["detections"]))),
        ("fault at, s of the cycle", lambda m: _f(m["opened_s"], ".3f")),
        ("reconfigured at, s", lambda m: _f(m["reconfigured_s"], ".3f")),
        ("fault to reconfiguration, ms", lambda m: _f(m["detection_ms"], ".0f")),
        ("torque ripple before / after reconfiguration, p.u.",
         lambda m: f"{_f(m['ripple_before'], '.3f')} / {_f(m['ripple_after'], '.3f')}"),
        ("steam back (850 rpm asked): mean shaft speed, rpm",
         lambda m: f"{_f(m['back_rpm'], '.0f')} of {_f(m['back_ref_rpm'], '.0f')}"),
        ("bench motor torque, peak, N·m", lambda m: _f(m["bench_torque_max"], ".2f")),
        ("motor torque, peak, p.u. of full-scale rated", lambda m: _f(m["torque_max_pu"], ".2f")),
        ("−armature current against propeller torque: correlation",
         lambda m: _f(m["ia_qp_r"], ".4f")),
    ]
    head = "| | " + " | ".join(m["scenario"] for m in rows) + " |"
    rule = "| --- |" + " ---: |" * len(rows)
    return "\n".join([head, rule] + [f"| {name} | " + " | ".join(f(m) for m in rows) + " |"
                                     for name, f in lines])


def figures(healthy: RunDir, faulty: list[RunDir], where: Path, page: Path) -> str:
    """Each faulty run's figures beside the healthy run's, as PNGs under ``where``; the page's
    links to them (relative to ``page``)."""
    out = []
    for run in faulty:
        scenario = (run.summary or {}).get("scenario", run.path.name)
        d = where / scenario
        d.mkdir(parents=True, exist_ok=True)
        for p in beside_healthy(run, healthy, d):
            out.append(f"![{scenario}: {p.stem}, healthy left]({p.relative_to(page.parent)})")
    return "\n\n".join(out)


ABOUT = """\
The paper's Figs. 20–28 over the whole 45,000 s danish_seine cycle, from electrical `hil sil`
runs (host and software bench in lockstep through the codec). The healthy run has the drive's
open-phase detection on, so it is also the run over which the detection must never trip; the
faulty runs open their phases at the time their scenario states and reconfigure on the drive's
own detection (profiles/scenarios/, docs/studies/faulty-cycle.md). In the figures the healthy
run is on the left, in p.u.: speed of the rated 900 rpm, torque of the full-scale rated torque,
armature current of the bench's rated torque / kΦ."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.lab.faulty_cycles",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("healthy", type=Path)
    ap.add_argument("faulty", type=Path, nargs="+")
    ap.add_argument("--note", default="", help="how the runs were made (alone, side by side, "
                    "beside what): their wall times are this machine's at the time")
    ap.add_argument("--write", type=Path, nargs="?", const=PAGE, default=None, metavar="PAGE",
                    help=f"write the page and its figures (default {PAGE})")
    args = ap.parse_args(argv)
    try:
        healthy = load_run(args.healthy)
        faulty = [load_run(p) for p in args.faulty]
        for run in (healthy, *faulty):
            if run.signals is None or run.summary is None or "bench_torque_Nm" not in run.signals:
                raise HilError(f"{run.path}: not an emulated run (hil sil, run) with its "
                               "signals.csv and summary.json")
    except HilError as exc:
        print(f"faulty_cycles: {exc}", file=sys.stderr)
        return 2
    rows = [measure(r) for r in (healthy, *faulty)]
    text = table(rows)
    print(text)
    if args.write is not None:
        from hil.lab.benchmarks import write_page
        where = args.write.with_suffix("")
        shutil.rmtree(where, ignore_errors=True)
        note = f"\n\n{args.note}" if args.note else ""
        body = f"{ABOUT}\n\n{text}{note}\n\n{figures(healthy, faulty, where, args.write)}\n"
        command = shlex.join(["python", "-m", "hil.lab.faulty_cycles",
                              *(argv if argv is not None else sys.argv[1:])])
        write_page(args.write, "The navigation cycle healthy and with open phases (paper Figs. "
                   "20–28)", command, body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
