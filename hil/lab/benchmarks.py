"""Every benchmark of the project in one run, one table: what, figure, anchor figure, ratio.

    .venv/bin/python -m hil.lab.benchmarks [--quick] [--out DIR] [--only NAME ...]

Each figure stands beside an anchor measured in the same run on the same machine (cyclictest,
cantools, the 1 ms tick, an empty Python loop) or beside its target, so the ratio says more than
the figure on a shared, noisy VM. Runs, each in a subprocess as a user would run it: scheduler
lateness vs cyclictest (hil.lab.bench_timing, needs root for SCHED_FIFO), codec vs cantools
(hil.lab.bench_codec), hil simulate (hil.lab.bench_simulate), bench model per tick
(hil.lab.bench_model_speed), replay check vs python-can's LogReader (hil.lab.bench_replay);
and in this process hil sil's real-time factor plus the emulator's and host tick's cost per
1 ms tick (hil.lab.bench_lockstep). --quick shortens every one for CI (about 1.5 min); the full
run takes about 5.5 min on 2 cores. Writes DIR/bench.md and DIR/bench.json (default runs/bench).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

from hil.lab._rows import Row, Skipped, markdown_table, text_table

ROOT = Path(__file__).resolve().parents[2]   # the checkout: the benchmarks' working directory


def _run(module: str, *args: str, timeout: float = 600) -> str:
    """What ``python -m hil.lab.MODULE ARGS`` prints."""
    cmd = [sys.executable, "-m", f"hil.lab.{module}", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    # bench_codec exits 1 when its target is missed: still a measurement
    if proc.returncode not in (0, 1) or not proc.stdout.strip():
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"hil.lab.{module} exited {proc.returncode}: {tail}")
    return proc.stdout


def timing(quick: bool, work: Path) -> list[Row | Skipped]:
    """Scheduler wake-up lateness against cyclictest, same CPU, same duration, one run."""
    out = work / "bench_timing.json"
    _run("bench_timing", "--json", str(out), *(["--quick"] if quick else []))
    data = json.loads(out.read_text())
    rows: list[Row | Skipped] = []
    grants = data["cases"][0]["ours"]["grants"] if data["cases"] else ""
    for case in data["cases"]:
        ours, cyc = case["ours"], case.get("cyclictest")
        if cyc is None:
            rows.append(Skipped(f"scheduler lateness {case['name']}",
                                "cyclictest absent (apt-get install -y rt-tests)"))
            continue
        for q in ("p99", "p99.9"):
            rows.append(Row(f"scheduler wake-up lateness {q}, {case['name']}",
                            ours["lateness_us"][q], "µs", "cyclictest", cyc["lateness_us"][q],
                            source=f"hil.lab.bench_timing ({grants})"))
    return rows


_CODEC_LINE = re.compile(r"^(\w+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)$")


def codec(quick: bool, work: Path) -> list[Row | Skipped]:
    """Fast-path codec against cantools, encode + decode per cyclic frame (target ≤ 1/3)."""
    args = ["--repeat", "5", "--number", "500"] if quick else []
    rows: list[Row | Skipped] = []
    for line in _run("bench_codec", *args).splitlines():
        m = _CODEC_LINE.match(line.strip())
        if m:
            frame, fast, slow, _ = m.groups()
            rows.append(Row(f"codec encode+decode {frame} (target ≤ 0.33)", float(fast), "µs",
                            "cantools", float(slow), source="hil.lab.bench_codec"))
    return rows


def simulate(quick: bool, work: Path) -> list[Row | Skipped]:
    """hil simulate's danish_seine wall time (target < 20 s) and cost per step."""
    out = work / "bench_simulate.json"
    _run("bench_simulate", "--repeat", "1" if quick else "3", "--json", str(out))
    r = json.loads(out.read_text())
    src = "hil.lab.bench_simulate"
    return [
        Row(f"hil simulate danish_seine ({r['cycle_s']:,.0f} s), wall (target < 20 s)",
            r["wall_s_median"], "s", "target", r["target_wall_s"], source=src),
        Row(f"hil simulate, cost per step ({r['real_time_factor']:,.0f}× real time)",
            r["us_per_step"], "µs", "empty Python loop iteration",
            r["empty_loop_s"] / r["steps"] * 1e6, source=src),
    ]


_MODEL_LINE = re.compile(r"^\| (.+?) \| ([\d.]+) \| ([\d.]+)% \| (\d+) \|$")


def model_speed(quick: bool, work: Path) -> list[Row | Skipped]:
    """Bench model µs per 1 ms tick, i.e. the CPU share it takes at 1 kHz."""
    rows: list[Row | Skipped] = []
    for line in _run("bench_model_speed", "--ticks", "500" if quick else "3000").splitlines():
        m = _MODEL_LINE.match(line.strip())
        if m and "anchor" not in m.group(1):
            rows.append(Row(f"bench model per 1 ms tick: {m.group(1)}", float(m.group(2)), "µs",
                            "tick", 1000.0, source="hil.lab.bench_model_speed"))
    return rows


# bench_replay's report lines (it writes no JSON)
_REPLAY = {
    "reader": re.compile(r"LogReader iteration\s+([\d.]+) s\s+([\d,]+) frames/s"),
    "check": re.compile(r"replay check\s+([\d.]+) s\s+([\d,]+) frames/s"),
    "rtf": re.compile(r"check real-time factor\s+([\d.]+)×"),
    "play": re.compile(r"timing error µs: p50 ([\d.]+)\s+p99 ([\d.]+)"),
}
REPLAY_FULL_S = 60.0   # trace length in full mode: the script's 600 s default takes ~15 min
# a short cycle: hil sil --duration still simulates the reference over the whole cycle, which
# for danish_seine (45,000 s at the 1 ms tick) alone takes minutes
REPLAY_CYCLE = "maneuver_120s"


def replay(quick: bool, work: Path) -> list[Row | Skipped]:
    """replay check frames/s against python-can's LogReader, and 1× playback timing error."""
    length = ["--quick"] if quick else ["--duration", f"{REPLAY_FULL_S:g}"]
    text = _run("bench_replay", "--cycle", REPLAY_CYCLE, *length)
    found = {k: rx.search(text) for k, rx in _REPLAY.items()}
    src = "hil.lab.bench_replay"
    rows: list[Row | Skipped] = []
    if found["reader"] and found["check"]:
        fps = lambda m: float(m.group(2).replace(",", ""))  # noqa: E731
        rows.append(Row("replay check throughput (target ≥ 0.33 of LogReader)",
                        fps(found["check"]) / 1e3, "kframes/s", "python-can LogReader iterating",
                        fps(found["reader"]) / 1e3, source=src))
    if found["rtf"]:
        rows.append(Row("replay check real-time factor (target ≥ 100×)",
                        float(found["rtf"].group(1)), "×", "target", 100.0, source=src))
    if found["play"]:
        rows.append(Row("replay play at 1×, timing error p99 (target < 1 ms)",
                        float(found["play"].group(2)), "µs", "target", 1000.0, source=src))
    return rows or [Skipped(src, "output not understood")]


def lockstep(quick: bool, work: Path) -> list[Row | Skipped]:
    """hil sil's real-time factor, and the emulator's and the host tick's cost per tick."""
    from hil.lab.bench_lockstep import measure   # imports the runtime: only when asked for

    return measure(quick, work)


BENCHMARKS = {
    "timing": timing,
    "codec": codec,
    "simulate": simulate,
    "model": model_speed,
    "replay": replay,
    "sil": lockstep,
}


def machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"node": platform.node(), "cpus": os.cpu_count(), "cpu": cpu,
            "kernel": platform.release(), "python": platform.python_version(),
            "loadavg_1min": round(os.getloadavg()[0], 2),
            "root": os.geteuid() == 0 if hasattr(os, "geteuid") else None}


def write_page(path: Path, title: str, command: str, body: str) -> None:
    """A page of docs/measurements: the title, then the date, the machine (with its load
    average, these machines being shared) and the command that measured it, then ``body``."""
    m = machine()
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    where = (f"{m['cpu'] or platform.machine()}, {m['cpus']} logical cores, Python {m['python']}, "
             f"load average (1 min) {m['loadavg_1min']}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# {title}\n\n- **Date**: {stamp}\n- **Machine**: {where}\n"
                    f"- **Command**: `{command}`\n\n{body.rstrip()}\n", encoding="utf-8")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--quick", action="store_true", help="CI-scale durations (about 1.5 min)")
    ap.add_argument("--out", type=Path, default=Path("runs/bench"), help="where bench.md/json go")
    ap.add_argument("--only", nargs="+", choices=list(BENCHMARKS), help="run only these")
    args = ap.parse_args(argv)
    names = args.only or list(BENCHMARKS)
    rows: list[Row] = []
    skipped: list[Skipped] = []
    seconds: dict[str, float] = {}
    started = time.strftime("%Y-%m-%d %H:%M")
    load_before = round(os.getloadavg()[0], 2)
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as work:
        for name in names:
            print(f"bench: {name} ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            try:
                got = BENCHMARKS[name](args.quick, Path(work))
            except Exception as exc:   # one broken benchmark must not hide the others
                traceback.print_exc(file=sys.stderr)
                got = [Skipped(name, f"failed: {type(exc).__name__}: {exc}")]
            seconds[name] = time.perf_counter() - t0
            rows += [r for r in got if isinstance(r, Row)]
            skipped += [r for r in got if isinstance(r, Skipped)]
    m = machine()
    mode = "quick" if args.quick else "full"
    header = (f"{started}, {mode} mode, {m['node']}: {m['cpus']} vCPUs "
              f"({m['cpu']}), Linux {m['kernel']}, Python {m['python']}; load average "
              f"{load_before:g} before, {m['loadavg_1min']:g} after; "
              f"{sum(seconds.values()):.0f} s in all")
    args.out.mkdir(parents=True, exist_ok=True)
    md = [f"Measured {header}.", "", markdown_table(rows)]
    md += [""] + [f"- skipped: {s.what}: {s.why}" for s in skipped] if skipped else []
    (args.out / "bench.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    (args.out / "bench.json").write_text(json.dumps({
        "date": started, "loadavg_1min_before": load_before, "mode": mode, "machine": m,
        "seconds": seconds, "rows": [r.as_dict() for r in rows],
        "skipped": [vars(s) for s in skipped]}, indent=1) + "\n", encoding="utf-8")
    print(header)
    print(text_table(rows))
    for s in skipped:
        print(f"skipped: {s.what}: {s.why}")
    sys.stdout.flush()
    print(f"→ {args.out / 'bench.md'}, {args.out / 'bench.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
