"""``hil sil``'s real-time factor with the electrical bench model (targets: ≥ 20× healthy, ≥ 15×
with a phase open before reconfiguration), and the split of a 1 ms tick's cost into its parts:
the host tick, the codec (every frame encoded and decoded, both ends), the emulator's CAN node,
the bench model, and the lockstep loop around them.

Both are measured on the pieces ``hil sil`` is built from (open_session → HostTick + Emulator →
run_sil): the real-time factor on a run left untouched, the split on a second run with a clock
around each part (its clocks add to the parts they wrap: the split's sum exceeds the untouched
tick by that much, stated in the table). Per-tick figures are medians over the ticks of each
case, robust against the time slices other processes take on a shared machine.

    .venv/bin/python -m hil.lab.bench_lockstep [--quick] [--save FILE.json]
                                              [--against FILE.json | --against-source]

``--save`` keeps this run's split; ``--against`` prints a saved split beside this one (the
same script run on an older tree with ``PYTHONPATH=that/tree`` gives the "before" column);
``--against-source`` runs it first from the sources (``HIL_COMPILED_MODULES=off``, in a child
process), to set this run beside it when ``hil compile`` has built the compiled copies.
hil.lab.benchmarks puts the real-time factors and the per-tick costs in its table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from enps_drivers.codec import FrameCodec
from hil import compiled
from hil.bench.emulator import Emulator
from hil.host.tick import HostTick
from hil.lab._rows import Row, Skipped
from hil.scenario import Event, Scenario
from hil.session.config import open_session
from hil.session.lockstep import run_sil

CYCLE = "maneuver_120s"
PAGE = Path("docs/measurements/tick-cost.md")
QUICK_S = 15.0       # simulated seconds in --quick
TARGETS = {"healthy": 20.0, "phase 1 open, before reconfiguration": 15.0}
PARTS = ("host tick", "codec", "emulator node", "bench model", "lockstep loop")
# a phase open from the cycle's start, never reconfigured: the drive's costliest electrical state
OPEN_BEFORE_FTC = Scenario("open_phase_1_no_ftc", "phase 1 open from the start, no reconfiguration",
                           (Event(t=0.0, open_phases=(1,)),))


def _pieces(case: str, duration):
    session = open_session(cycle=CYCLE, duration=duration)
    scenario = session.scenario if case == "healthy" else OPEN_BEFORE_FTC
    s = session.settings
    host = HostTick(s, session.plant, session.cycle, scenario, duration=duration,
                    receipts=False)   # as hil sil without --trace
    emulator = Emulator(session.bench, s.dt, accept_bench_ctrl=True)
    return session, host, emulator, int((host.duration + 30.0) / s.dt)


def real_time_factor(case: str, duration, runs: int = 5) -> tuple[float, float, float, bool]:
    """(wall ×, CPU ×, CPU µs per tick, electrical) of an untouched lockstep run: of ``runs``
    runs, the one of median CPU time (a shared machine's other work slows some of them)."""
    results = sorted((_untouched(case, duration) for _ in range(runs)), key=lambda r: r[2])
    return results[len(results) // 2]


def _untouched(case: str, duration) -> tuple[float, float, float, bool]:
    session, host, emulator, limit = _pieces(case, duration)
    emulator.model.step(emulator.model.reset(), _idle())   # the kernel loaded before the clock
    t0, c0 = time.perf_counter(), time.process_time()
    result = run_sil(host, emulator, limit)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    simulated = result.ticks * session.settings.dt
    return simulated / wall, simulated / cpu, cpu / result.ticks * 1e6, session.bench.electrical


def _idle():
    from hil.bench.model import BenchCommand
    return BenchCommand()


class _Clocks:
    """Nanoseconds per tick spent in each part, the codec's counted apart from the part that
    called it (host tick or emulator node)."""

    def __init__(self, limit: int):   # limit: ticks, at least the run's
        self.ns = {p: [0] * limit for p in PARTS}
        self.k = 0
        self.codec = 0          # codec ns of the current host or node call
        self.model = 0

    def wrap_codec(self, fn):
        clock = time.perf_counter_ns

        def timed(*a):
            t0 = clock()
            out = fn(*a)
            self.codec += clock() - t0
            return out
        return timed


def _instrument(host: HostTick, emulator: Emulator, clocks: _Clocks) -> None:
    """Clocks around each part of this run's pieces (instance attributes: this run only)."""
    for codec in (host.drivers.codec, emulator.node.codec):
        for fc in codec.frames.values():
            for name in ("encode", "decode", "decode_checked", "crc"):
                setattr(fc, name, clocks.wrap_codec(getattr(fc, name)))
    for receiver in (host.drivers.receiver, emulator.node.receiver):
        for stream in receiver._streams.values():   # the codec's checks, generated at start-up
            stream.verify = clocks.wrap_codec(stream.verify)
    clock = time.perf_counter_ns
    step, handle, release = host.step, emulator.handle, emulator.release
    model_step = emulator.model.step
    ns = clocks.ns

    def timed_model(*a):
        t0 = clock()
        out = model_step(*a)
        clocks.model += clock() - t0
        return out

    def timed_step(k, *a):
        clocks.k, clocks.codec = k, 0
        t0 = clock()
        out = step(k, *a)
        ns["host tick"][k] += clock() - t0 - clocks.codec
        ns["codec"][k] += clocks.codec
        return out

    def timed_node(fn):
        def timed(msg, *a):
            k = clocks.k
            clocks.codec = clocks.model = 0
            t0 = clock()
            out = fn(msg, *a)
            ns["emulator node"][k] += clock() - t0 - clocks.codec - clocks.model
            ns["codec"][k] += clocks.codec
            ns["bench model"][k] += clocks.model
            return out
        return timed

    host.step = timed_step
    emulator.handle = timed_node(handle)
    emulator.release = timed_node(release)
    emulator.model.step = timed_model


def split(case: str, duration) -> dict[str, float]:
    """Median µs per tick of each part over the run (the loop: the tick's rest)."""
    clocks = _Clocks(int((1e5 if duration is None else duration + 30.0) / 1e-3) + 1)
    packer = getattr(FrameCodec, "packer", None)
    if packer is not None:   # the encoders the senders build at construction, clocked too
        FrameCodec.packer = lambda *a, **kw: clocks.wrap_codec(packer(*a, **kw))
    try:
        session, host, emulator, limit = _pieces(case, duration)
    finally:
        if packer is not None:
            FrameCodec.packer = packer
    emulator.model.step(emulator.model.reset(), _idle())
    _instrument(host, emulator, clocks)
    clock = time.perf_counter_ns
    ends = [0] * (limit + 1)
    original_step = host.step

    def step_and_mark(k, *a):                  # the tick's boundaries, for the loop's share
        ends[k] = clock()
        return original_step(k, *a)

    host.step = step_and_mark
    result = run_sil(host, emulator, limit)
    n = result.ticks
    ends[n] = clock()
    parts = {p: v[1:n - 1] for p, v in clocks.ns.items()}
    whole = [ends[k + 1] - ends[k] for k in range(1, n - 1)]
    parts["lockstep loop"] = [w - sum(parts[p][i] for p in PARTS[:-1])
                              for i, w in enumerate(whole)]
    out = {p: statistics.median(v) / 1e3 for p, v in parts.items()}
    out["sum of the parts"] = sum(out[p] for p in PARTS)
    out["ticks"] = n
    return out


def measure(quick: bool, work: Path) -> list[Row | Skipped]:
    """The rows for hil.lab.benchmarks: real-time factors and the tick's split, per case."""
    duration = QUICK_S if quick else None
    label = f"{CYCLE}{f' (first {QUICK_S:g} s)' if quick else ''}"
    rows: list[Row | Skipped] = []
    for case, target in TARGETS.items():
        rtf, rtf_cpu, _, electrical = real_time_factor(case, duration)
        model = "electrical" if electrical else "mechanical"
        src = "hil.lab.bench_lockstep (hil.session.lockstep.run_sil)"
        rows.append(Row(f"hil sil {label}, {model} bench, {case}, real-time factor "
                        f"(target ≥ {target:g}×)", rtf, "×", "target", target, source=src))
        # on a shared VM the wall clock also counts other processes' time slices
        rows.append(Row(f"hil sil {label}, {model} bench, {case}, the same on process CPU time",
                        rtf_cpu, "×", "target", target, source=src + " (time.process_time)"))
        got = split(case, duration)
        for part in PARTS:
            rows.append(Row(f"{case}: {part}, median µs per 1 ms tick", got[part], "µs",
                            "tick", 1e3, source="hil.lab.bench_lockstep (clocked run)"))
    return rows


def run_cases(duration) -> dict:
    result = {}
    for case in TARGETS:
        rtf, rtf_cpu, cpu_us, _ = real_time_factor(case, duration)
        result[case] = {"real-time × (wall)": rtf, "real-time × (CPU)": rtf_cpu,
                        "CPU µs per tick, untouched run": cpu_us, **split(case, duration)}
    return result


def _table(now: dict, before: dict | None, labels=("before", "now")) -> list[list[str]]:
    """Header row, then one row per figure: each case's "before" and "now" columns."""
    keys = ["real-time × (wall)", "real-time × (CPU)", "CPU µs per tick, untouched run",
            *PARTS, "sum of the parts"]
    head = ["per tick (µs, medians) / real time ×"]
    for case in now:
        head += [f"{case}: {labels[0]}", labels[1]] if before is not None else [case]
    body = []
    for key in keys:
        row = [key]
        for case, got in now.items():
            if before is not None:
                row.append(f"{before.get(case, {}).get(key, float('nan')):.1f}")
            row.append(f"{got[key]:.1f}")
        body.append(row)
    return [head, *body]


def side_by_side(now: dict, before: dict | None, labels=("before", "now")) -> str:
    rows = _table(now, before, labels)
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    line = lambda r: "  ".join(c.ljust(widths[0]) if i == 0 else c.rjust(widths[i])  # noqa: E731
                               for i, c in enumerate(r))
    return "\n".join([line(rows[0]), "  ".join("-" * w for w in widths), *map(line, rows[1:])])


def markdown(now: dict, before: dict | None, labels=("before", "now")) -> str:
    head, *body = _table(now, before, labels)
    return "\n".join(["| " + " | ".join(head) + " |",
                      "| --- |" + " ---: |" * (len(head) - 1),
                      *("| " + " | ".join(r) + " |" for r in body)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"the first {QUICK_S:g} s of the cycle")
    ap.add_argument("--save", type=Path, metavar="FILE.json", help="keep this run's figures")
    ap.add_argument("--against", type=Path, metavar="FILE.json",
                    help="print a saved run's figures beside this one's")
    ap.add_argument("--against-source", action="store_true",
                    help="run from the sources first (HIL_COMPILED_MODULES=off, a child process) "
                         "and print that beside this run")
    ap.add_argument("--write", type=Path, nargs="?", const=PAGE, default=None, metavar="PAGE",
                    help=f"also write the table to PAGE (default {PAGE})")
    args = ap.parse_args(argv)
    before = json.loads(args.against.read_text()) if args.against else None
    labels = ("before", "now")
    if args.against_source:
        before, labels = _from_source(args.quick), ("from source", "compiled")
    loaded = compiled.loaded()
    now = run_cases(QUICK_S if args.quick else None)
    if args.save:
        args.save.write_text(json.dumps(now, indent=1))
    print(f"hil sil {CYCLE}{f' (first {QUICK_S:g} s)' if args.quick else ''}, electrical bench; "
          f"targets: {', '.join(f'{c} ≥ {t:g}×' for c, t in TARGETS.items())}")
    print(side_by_side(now, before, labels))
    note = ("The clocked run's parts include the clocks' own cost; the untouched run's CPU per "
            "tick is the cost without them (the median of five runs). "
            f"This run's modules: {sum(loaded.values())} of {len(loaded)} of the tick's "
            "from compiled copies (hil compile).")
    print(note)
    if args.write is not None:
        from hil.lab.benchmarks import write_page
        command = " ".join(["python -m hil.lab.bench_lockstep", *(argv if argv is not None
                                                                   else sys.argv[1:])])
        title = f"hil sil {CYCLE}{f' (first {QUICK_S:g} s)' if args.quick else ''}, electrical bench"
        targets = ", ".join(f"{c} ≥ {t:g}×" for c, t in TARGETS.items())
        before_text = (f"\"before\" is `{args.against.name}`, saved by this script with `--save` "
                       "on an earlier tree. " if args.against else
                       "\"from source\" is the same script run first from the modules' sources, "
                       "in a child process. " if args.against_source else "")
        write_page(args.write, f"The cost of one lockstep tick: {title}", command,
                   f"Targets: {targets}. {before_text}{note}\n\n{markdown(now, before, labels)}")
    return 0


def _from_source(quick: bool) -> dict:
    """:func:`run_cases` in a child process that imports every module from its source."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "source.json"
        env = {**os.environ, compiled.OFF_VARIABLE: "off"}
        subprocess.run([sys.executable, "-m", "hil.lab.bench_lockstep", "--save", str(out),
                        *(["--quick"] if quick else [])], env=env, check=True,
                       stdout=subprocess.DEVNULL)
        return json.loads(out.read_text())


if __name__ == "__main__":
    sys.exit(main())
