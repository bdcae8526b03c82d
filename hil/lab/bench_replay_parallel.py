"""What checkpoints buy ``replay check``: a long trace checked in segments on 2 workers
against 1, and a divergence in its last minute found from its checkpoint against the
sequential check, side by side in one run.

    python -m hil.lab.bench_replay_parallel [--run DIR] [--seconds 3600] [--checkpoint-every 60]
                                            [--repeat 1] [--write]

Without ``--run`` it records the trace first (``hil sil --mechanical --trace`` of danish_seine
for ``--seconds``; at 1 kHz an hour takes some 10 minutes of one core). Then, ``--repeat``
times each, interleaved: ``replay check --workers 1`` and ``--workers 2`` (a LocalCluster each,
start-up included), and on a copy whose HOST_CMD in the last minute has one signal changed
(its E2E CRC computed again by the codec) the sequential check and ``--from`` the checkpoint
before it. Prints medians, their ratios, the verdicts and the load average, and with
``--write`` puts the table into docs/measurements/replay-parallel.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "measurements" / "replay-parallel.md"
PLANTED_SIGNAL = "LoadTorqueRef"


def record(out: Path, seconds: float, every_s: float) -> Path:
    """A run folder with a trace of ``seconds`` of danish_seine and its checkpoints."""
    from hil.cli import main
    code = main(["sil", "--mechanical", "--cycle", "danish_seine", "--duration", f"{seconds:g}",
                 "--trace", "--checkpoint-every", f"{every_s:g}", "--no-figures", "--out",
                 str(out)])
    if code != 0:
        raise SystemExit(f"hil sil exited {code}")
    return out


def rewrite_run(src: Path, dst: Path, edit=lambda n, msg: msg) -> None:
    """Copy run folder ``src`` to ``dst``, its frames written again one by one (``edit(n, msg)``
    may change frame n) through the host's recorder, cut at the same checkpoints: the
    checkpoints' offsets and the manifest's trace record describe the new file."""
    from hil.host.checkpoint import CHECKPOINTS
    from hil.record import FrameRecorder
    from hil.replay.source import open_trace

    dst.mkdir(parents=True, exist_ok=True)
    manifest = json.loads((src / "manifest.json").read_text())
    lines = [json.loads(t) for t in (src / CHECKPOINTS).read_text().splitlines() if t]
    cuts = {line["trace"]["frames"]: line for line in lines}
    name = manifest["trace"]["file"]
    with FrameRecorder(dst / name) as rec:
        for n, msg in enumerate(open_trace(src / name)):
            if n in cuts:
                cuts[n]["trace"]["frames"], cuts[n]["trace"]["offset"] = rec.boundary()
            rec.write(edit(n, msg), msg.is_rx)
    manifest["trace"]["bytes"] = (dst / name).stat().st_size
    (dst / "manifest.json").write_text(json.dumps(manifest))
    (dst / CHECKPOINTS).write_text("".join(json.dumps(x, separators=(",", ":")) + "\n"
                                           for x in lines))


def plant(src: Path, dst: Path, t_s: float) -> int:
    """``src`` copied to ``dst`` with the HOST_CMD of the tick at ``t_s`` s changed: its
    LoadTorqueRef one step of the DBC's resolution up, the frame's CRC computed again (its
    counter kept). Returns that tick."""
    from enps_drivers.codec import Codec
    from enps_drivers.dbc import load_protocol
    from hil.replay.ticks import Wire

    wire = Wire()
    cmd = Codec(load_protocol())["HOST_CMD"]
    step = cmd.spec.signal(PLANTED_SIGNAL).scale
    dt = 1.0 / json.loads((src / "manifest.json").read_text())["rate_hz"]
    target = round(t_s / dt)
    seen = []
    commands = {"n": -1}        # the 16-bit Tick wraps: the command's place tells its tick

    def edit(n, msg):
        if msg.arbitration_id == cmd.frame_id and not msg.is_rx:
            commands["n"] += 1
            if commands["n"] == target and wire.command_tick(msg) == target % wire.tick_mod:
                values = dict(cmd.decode(bytes(msg.data)))
                up = values[PLANTED_SIGNAL] + step <= cmd.spec.signal(PLANTED_SIGNAL).maximum
                values[PLANTED_SIGNAL] += step if up else -step
                msg.data = bytearray(cmd.encode(values))      # counter kept, CRC computed
                seen.append(n)
        return msg

    rewrite_run(src, dst, edit)
    if not seen:
        raise SystemExit(f"no HOST_CMD at tick {target} in {src}")
    return target


def _timed(argv: list[str]) -> tuple[float, int, str]:
    """(wall s, exit status, first line) of ``hil replay check ARGV`` in a fresh process."""
    import subprocess
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "hil", "replay", "check", *argv],
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    first = (p.stdout.strip().splitlines() or [p.stderr.strip()])[0]
    return wall, p.returncode, first


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=Path, default=None, help="a recorded run folder (with "
                                                           "checkpoints) instead of recording one")
    ap.add_argument("--seconds", type=float, default=3600.0, help="trace length to record")
    ap.add_argument("--checkpoint-every", type=float, default=60.0, metavar="S",
                    help="checkpoint interval of the recording")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each long check (medians)")
    ap.add_argument("--write", action="store_true", help=f"write {DOC}")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="hil-replay-par-") as tmp:
        run = args.run or record(Path(tmp) / "run", args.seconds, args.checkpoint_every)
        manifest = json.loads((run / "manifest.json").read_text())
        dt = 1.0 / manifest["rate_hz"]
        ticks = manifest["ticks"]
        length = ticks * dt
        planted = Path(tmp) / "planted"
        tick = plant(run, planted, length - 30.0)          # in the last minute
        from hil.host.checkpoint import read_checkpoints
        before = max(c.t_s for c in read_checkpoints(run / "checkpoints.jsonl")
                     if c.tick <= tick)
        cases = {
            "1 worker": [str(run), "--workers", "1"],
            "2 workers": [str(run), "--workers", "2"],
            "sequential, planted": [str(planted)],
            "--from its checkpoint, planted": [str(planted), "--from", f"{before:g}"],
        }
        shown = {name: " ".join(["RUN" if a == str(run) else "PLANTED" if a == str(planted)
                                 else a for a in argv_]) for name, argv_ in cases.items()}
        got = {name: [] for name in cases}
        loads = []
        for _ in range(args.repeat):
            for name, argv_ in cases.items():
                loads.append(os.getloadavg()[0])
                got[name].append(_timed(argv_))
                w, code, line = got[name][-1]
                print(f"{name}: {w:.1f} s, exit {code}: {line}", flush=True)
        loads.append(os.getloadavg()[0])
    med = {name: statistics.median(w for w, _, _ in runs) for name, runs in got.items()}
    verdicts = {name: {(c, line.split(": ", 1)[-1].split(" (")[0]) for _, c, line in runs}
                for name, runs in got.items()}
    speedup = med["1 worker"] / med["2 workers"]
    seek = med["--from its checkpoint, planted"] / med["sequential, planted"]
    same = verdicts["1 worker"] == verdicts["2 workers"]
    found = verdicts["sequential, planted"] == verdicts["--from its checkpoint, planted"] and \
        all(c == 1 for c, _ in verdicts["sequential, planted"])
    lines = [
        "# replay check in segments and from a checkpoint",
        "",
        f"- **Date and machine**: {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, "
        f"{platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; "
        f"shared with other work: load average (1 min) {min(loads):.2f} to {max(loads):.2f} "
        "during the runs.",
        f"- **Command**: `python -m hil.lab.bench_replay_parallel --repeat {args.repeat}"
        f"{' --run ' + str(args.run) if args.run else ''} --write`",
        f"- **Trace** (RUN): `hil sil --mechanical --cycle danish_seine --duration "
        f"{manifest['options'].get('duration'):g} --trace "
        f"--checkpoint-every {manifest.get('checkpoints', {}).get('every_ticks', 0) * dt:g}`: "
        f"{ticks:,} ticks ({length:,.0f} s at {1 / dt:g} Hz), "
        f"{manifest['trace']['frames']:,} frames, {manifest.get('checkpoints', {}).get('count', 0)} "
        f"checkpoints; PLANTED: its copy with HOST_CMD.{PLANTED_SIGNAL} of tick {tick:,} "
        f"(t = {tick * dt:g} s) one step up, CRC computed again.",
        f"- Each case a fresh `hil replay check` process (Dask start-up included), median of "
        f"{args.repeat}.",
        "",
        "| case | median wall s | runs | verdict |",
        "| --- | --- | --- | --- |",
    ]
    for name, runs in got.items():
        v = "; ".join(sorted(f"exit {c}: {t}" for c, t in verdicts[name]))
        lines.append(f"| {name}: `hil replay check {shown[name]}` | {med[name]:.1f} | "
                     f"{', '.join(f'{w:.1f}' for w, _, _ in runs)} | {v} |")
    lines += [
        "",
        f"- 2 workers against 1: **{speedup:.2f}×** (target ≥ 1.7), same verdict: "
        f"**{'yes' if same else 'NO'}**.",
        f"- The planted divergence from its checkpoint against the sequential check: "
        f"**{seek:.3f}** of its time (target < 0.1), same tick found: "
        f"**{'yes' if found else 'NO'}**.",
        f"- {os.cpu_count()} CPUs shared: with the load average above {os.cpu_count()}, a second "
        "worker gets what the other work leaves of a core, which bounds the speed-up.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        DOC.write_text(text, encoding="utf-8")
        print(f"→ {DOC}")
    return 0 if same and found else 1


if __name__ == "__main__":
    sys.exit(main())
