"""The compiled bench kernel against the readable reference, side by side in one run.

Three measurements, each with both paths in the same process, alternating so a change of load
on the machine hits both:

* the bench model alone, µs per 1 ms tick (median) in every mode: healthy, one phase open
  before and after reconfiguration, two phases open, switching VSI, and the mechanical mode;
* the kernel's first-call cost: compiling into an empty cache, then loading from it (fresh
  processes);
* electrical ``hil sil`` on the maneuver cycle, healthy and with phase 1 open: real-time
  factor over the whole run and over the ticks of each drive state, with the split of the cost
  per tick (host tick, emulator node, bench model; the codec's share measured alone).

    python -m hil.lab.bench_kernel [--ticks 2000] [--write docs/measurements/kernel.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import gc
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from collections import Counter, defaultdict
from contextlib import contextmanager
from pathlib import Path

from hil import compiled
from hil.bench import kernel
from hil.bench.model import BenchCommand, BenchModel
from hil.bench.profile import load_bench
from hil.lab.bench_model_speed import settle
from hil.lab.benchmarks import machine

DT = 1e-3


# -- the bench model alone --------------------------------------------------------------------
def model_cases(p):
    w, tn = p.pmsm.omega_rated, p.pmsm.torque_rated
    run = BenchCommand(speed_ref=w, tl_ref=tn, drive_enable=True, load_enable=True)
    derated = BenchCommand(speed_ref=0.8 * w, tl_ref=1.4, drive_enable=True, load_enable=True,
                           ftc_enable=True)
    before = dataclasses.replace(derated, ftc_enable=False)
    switching = dataclasses.replace(p, drive=dataclasses.replace(p.drive, vsi="switching"))
    mech = dataclasses.replace(p, electrical=False)
    return [
        ("healthy (rated point)", p, run, 0),
        ("phase a open, before reconfiguration", p, before, 1),
        ("phase a open, reconfigured", p, derated, 1),
        ("phases a+c open, reconfigured", p, derated, 5),
        ("switching VSI, phase a open, reconfigured", switching, derated, 1),
        ("mechanical mode, healthy", mech, run, 0),
        ("mechanical mode, phase a open, before reconfiguration", mech, before, 1),
        ("mechanical mode, phase a open, reconfigured", mech, derated, 1),
    ]


def time_model(params, cmd, mask, ticks, block=100):
    """Median s per tick of the reference and the compiled path, timed in alternating blocks."""
    models = {"reference": BenchModel(params, DT, compiled=False),
              "compiled": BenchModel(params, DT, compiled=kernel.available())}
    states = {name: settle(m, cmd, mask) for name, m in models.items()}
    times = defaultdict(list)
    clock = time.perf_counter
    for _ in range(max(1, ticks // block)):
        for name, m in models.items():
            s = states[name]
            for _ in range(block):
                t0 = clock()
                s, _ = m.step(s, cmd, mask)
                times[name].append(clock() - t0)
            states[name] = s
    return {name: statistics.median(t) for name, t in times.items()}


# -- open phases in the mechanical mode against the electrical mode ---------------------------
def mechanical_vs_electrical(p):
    """Steady state with phase(s) open, healthy loops (before reconfiguration) and reconfigured:
    rows of (case, quantity, electrical, mechanical)."""
    w = p.pmsm.omega_rated
    elec = BenchModel(p, DT)
    mech = BenchModel(dataclasses.replace(p, electrical=False), DT)
    rows = []
    for frac, tl, mask, ftc in ((0.5, 1.0, 1, False), (0.8, 1.4, 1, False), (0.3, 0.5, 1, False),
                                (0.5, 1.0, 5, False), (0.5, 1.0, 1, True), (0.5, 1.0, 5, True)):
        cmd = BenchCommand(speed_ref=frac * w, tl_ref=tl, drive_enable=True, load_enable=True,
                           ftc_enable=ftc)
        got = {}
        for name, model in (("electrical", elec), ("mechanical", mech)):
            s = model.reset()
            for _ in range(2000):
                s, _ = model.step(s, dataclasses.replace(cmd, ftc_enable=False))
            torque, speed = [], []
            for k in range(1000):
                s, fb = model.step(s, cmd, mask)
                if k >= 300:
                    torque.append(fb.drive.torque)
                    speed.append(fb.drive.speed)
            got[name] = (statistics.fmean(torque), statistics.pstdev(torque),
                         max(speed) - min(speed))
        case = (f"{'+'.join('abcde'[k] for k in range(5) if mask >> k & 1)} open, "
                f"{'reconfigured' if ftc else 'before reconfiguration'}, "
                f"{frac * p.pmsm.n_rated_rpm:.0f} rpm, TL {tl:g} N·m")
        for j, q in enumerate(("mean torque, N·m", "torque std, N·m", "speed ripple p-p, rad/s")):
            rows.append((case, q, got["electrical"][j], got["mechanical"][j]))
    t0 = time.perf_counter()
    BenchModel(dataclasses.replace(p, electrical=False), DT).ripple_table(1)
    return rows, time.perf_counter() - t0


# -- first-call cost ---------------------------------------------------------------------------
_FIRST_CALL = """
import time
t0 = time.perf_counter()
from hil.bench.model import BenchCommand, BenchModel
from hil.bench.profile import load_bench
from hil.lab.benchmarks import machine
m = BenchModel(load_bench(), 1e-3, compiled=True)
t1 = time.perf_counter()
m.step(m.reset(), BenchCommand(speed_ref=10.0, drive_enable=True))
t2 = time.perf_counter()
m.step(m.reset(), BenchCommand(speed_ref=10.0, drive_enable=True))
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def first_call_costs():
    """(import + model build s, first step s) with an empty numba cache, then with it filled."""
    out = []
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for _ in ("cold", "warm"):
            done = subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, check=True,
                                  capture_output=True, text=True)
            out.append(tuple(float(v) for v in done.stdout.split()))
    return out


# -- electrical hil sil ------------------------------------------------------------------------
@contextmanager
def _kernel_env(compiled: bool):
    old = os.environ.get("HIL_BENCH_KERNEL")
    os.environ["HIL_BENCH_KERNEL"] = "compiled" if compiled else "reference"
    try:
        yield
    finally:
        if old is None:
            del os.environ["HIL_BENCH_KERNEL"]
        else:
            os.environ["HIL_BENCH_KERNEL"] = old


def time_sil(scenario, compiled, duration=None):
    """The lockstep loop of hil.session.lockstep.run_sil with a clock around each part of a tick."""
    from hil.bench.emulator import Emulator
    from hil.host.tick import HostTick
    from hil.session.config import open_session

    session = open_session(cycle="maneuver_120s", scenario=scenario, duration=duration)
    host = HostTick(session.settings, session.plant, session.cycle, session.scenario,
                    duration=duration)
    with _kernel_env(compiled):
        emulator = Emulator(session.bench, session.settings.dt, accept_bench_ctrl=True)
    assert emulator.model.compiled == compiled
    model_step = emulator.model.step
    clock = time.perf_counter
    spent = [0.0]

    def timed_step(*a):
        t0 = clock()
        out = model_step(*a)
        spent[0] += clock() - t0
        return out

    emulator.model.step = timed_step
    per_state = defaultdict(lambda: defaultdict(list))
    frames = Counter()
    to_host: list = []
    limit = int((host.duration + 30.0) / session.settings.dt)
    gc.collect()
    cpu0 = time.process_time()
    wall0 = clock()
    for k in range(limit):
        t0 = clock()
        out = host.step(k, to_host)
        t1 = clock()
        spent[0] = 0.0
        answers = []
        for m in out.frames:
            answers += emulator.handle(m, k)
        answers += emulator.release(k)
        t2 = clock()
        to_host = answers
        state = emulator.fb.drive.state.name if emulator.fb is not None else "OFF"
        row = per_state[state]
        row["host"].append(t1 - t0)
        row["node"].append(t2 - t1 - spent[0])
        row["model"].append(spent[0])
        row["total"].append(t2 - t0)
        for m in out.frames + answers:
            frames[m.arbitration_id] += 1
        if host.done:
            break
    wall = clock() - wall0
    cpu = time.process_time() - cpu0
    sim = (k + 1) * session.settings.dt
    return {"ticks": k + 1, "wall": wall, "rtf": sim / wall, "rtf_cpu": sim / cpu,
            "per_state": per_state, "frames": frames}


def codec_cost(frames: Counter, ticks: int):
    """s per tick of encoding and decoding the run's frames (each frame once each way)."""
    from enps_drivers.codec import Codec

    codec = Codec()
    total = 0.0
    for fid, count in frames.items():
        fc = codec.by_id.get(fid)
        if fc is None:
            continue
        values = {}
        for s in fc.spec.signals:
            if s.name in fc.inputs:
                lo = s.minimum if s.minimum is not None else 0
                hi = s.maximum if s.maximum is not None else 0
                values[s.name] = (round((lo + hi) / 2 / s.scale) * s.scale if s.scale != 1
                                  else int((lo + hi) // 2))
        data = fc.encode(values)
        t = min(timeit.repeat(lambda: fc.decode(fc.encode(values)), number=500, repeat=5)) / 500
        total += t * count
        del data
    return total / ticks


# -- the report --------------------------------------------------------------------------------
def _machine() -> str:
    m = machine()
    return f"{m['cpu'] or platform.machine()}, {m['cpus']} logical cores, Python {m['python']}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000, help="timed ticks per case and path")
    ap.add_argument("--sil-duration", type=float, default=None,
                    help="cut the sil runs to this many s (default: the whole 120 s cycle)")
    ap.add_argument("--write", type=Path, default=None, metavar="FILE.md",
                    help="also write the tables to this file")
    args = ap.parse_args(argv)
    if not kernel.available():
        print("numba is not installed: only the reference path can run (pip install "
              "'enps-hil[fast]')", file=sys.stderr)
        return 2
    p = load_bench()
    load0 = os.getloadavg()
    lines = []
    say = lines.append
    numba_version = __import__("numba").__version__
    say(f"Measured {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on "
        f"{_machine()}, numba {numba_version}.")
    off = "" if compiled.enabled() else f"{compiled.OFF_VARIABLE}=off "
    say(f"Command: `{off}python -m hil.lab.bench_kernel {' '.join(argv or sys.argv[1:])}`".replace(
        " `", " `").rstrip())
    copies = [n for n, copy in compiled.loaded().items() if copy]
    say(f"Modules from compiled copies (hil compile): {', '.join(copies) or 'none'}.")
    say("")

    cold, warm = first_call_costs()
    say("### First call of the compiled kernel (fresh process)\n")
    say("| numba cache | import + model build, s | first tick, s | second tick, µs |")
    say("| --- | --- | --- | --- |")
    say(f"| empty (compiles) | {cold[0]:.2f} | {cold[1]:.2f} | {cold[2] * 1e6:.1f} |")
    say(f"| filled (loads) | {warm[0]:.2f} | {warm[1]:.2f} | {warm[2] * 1e6:.1f} |")
    say("")

    say(f"### The bench model alone: median µs per 1 ms tick ({args.ticks} ticks per path, "
        f"alternating blocks of 100)\n")
    say("| case | reference (pure Python) | compiled | reference / compiled | "
        "compiled, CPU at 1 kHz |")
    say("| --- | --- | --- | --- | --- |")
    for name, params, cmd, mask in model_cases(p):
        t = time_model(params, cmd, mask, args.ticks)
        r, c = t["reference"], t["compiled"]
        say(f"| {name} | {r * 1e6:.1f} | {c * 1e6:.1f} | {r / c:.1f}× | {c / DT:.2%} |")
    say("\n(The mechanical mode does not use the kernel: both columns run the same code.)\n")

    rows, fit_s = mechanical_vs_electrical(p)
    say("### Open phases in the mechanical mode against the electrical mode (steady state, "
        "700 ticks after 300 of settling)\n")
    say("| case | quantity | electrical | mechanical | difference |")
    say("| --- | --- | --- | --- | --- |")
    for case, q, e, m in rows:
        # a reconfigured drive's ripple is ~1e-5 of its torque: no relative figure for zero
        diff = f"{(m - e) / abs(e):+.1%}" if abs(e) > 1e-3 else f"both ≈ 0 ({m - e:+.1g})"
        say(f"| {case} | {q} | {e:.4g} | {m:.4g} | {diff} |")
    say(f"\nFitting the ripple table of one open-phase mask (at its first use): {fit_s:.2f} s.\n")

    say("### Electrical `hil sil`, maneuver_120s: real-time factor and cost per tick\n")
    say("Real time × is simulated time over wall time, and over this process's CPU time (what "
        "a core of its own would give on this machine); 'in it' is over the ticks spent in "
        "that drive state, from the median cost of a tick there. Per-tick columns are medians."
        "\n")
    say("| scenario | bench model path | ticks | real time × (wall) | real time × (CPU) | "
        "drive state | ticks in it | real time × in it | host tick, µs | emulator node, µs | "
        "bench model, µs | emulator + model, CPU at 1 kHz |")
    say("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    codec_rows = []
    for scenario in ("healthy", "open_phase_1"):
        for kernel_path in (False, True):
            res = time_sil(scenario, kernel_path, args.sil_duration)
            first = True
            for state, row in sorted(res["per_state"].items()):
                med = {k: statistics.median(v) for k, v in row.items()}
                rtf_state = DT / med["total"]
                head = (f"| {scenario} | {'compiled' if kernel_path else 'reference'} | "
                        f"{res['ticks']:,} | {res['rtf']:.1f} | {res['rtf_cpu']:.1f} |" if first
                        else "| | | | | |")
                first = False
                say(f"{head} {state} | {len(row['total']):,} | {rtf_state:.1f} | "
                    f"{med['host'] * 1e6:.1f} | {med['node'] * 1e6:.1f} | "
                    f"{med['model'] * 1e6:.1f} | {(med['node'] + med['model']) / DT:.2%} |")
            if kernel_path:
                codec_rows.append((scenario, codec_cost(res["frames"], res["ticks"])))
    say("")
    for scenario, c in codec_rows:
        say(f"Codec ({scenario}): encode + decode of the run's frames, {c * 1e6:.1f} µs per "
            f"tick, measured alone; part of the host tick and emulator node columns.")
    say("")
    load1 = os.getloadavg()
    say(f"Load average (1, 5, 15 min): {', '.join(f'{v:.1f}' for v in load0)} at the start, "
        f"{', '.join(f'{v:.1f}' for v in load1)} at the end.")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write is not None:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text("# Compiled bench kernel: measurements\n\nWritten by "
                              "`python -m hil.lab.bench_kernel`; see docs/kernel.md.\n\n" + text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
