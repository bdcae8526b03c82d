"""Soak: the host tick and the bench emulator in lockstep SIL (mechanical bench model) for a
long run — by default 3.6 million ticks, one hour at 1 kHz of the Danish-seine cycle's first
hour — with memory, tick drift and counter wrap-around checked as it goes.

Measured every ``--every`` ticks: resident set size (/proc/self/statm) and the interpreter's
allocated blocks (sys.getallocatedblocks, which a per-tick leak of even one object makes grow
linearly). Checked every tick: the HOST_CMD Tick the emulator decodes is the host's k modulo
2^16 (it wraps every 65.536 s at 1 kHz), every frame at both ends passes the reception rules
(a counter that wrapped wrong — 4-bit alive counters 0..14 — would be a repeated or skipped
counter), and at sampled ticks the feedback answers the previous tick's command, recovered
from its 8-bit TickEcho across wraps. At the end: the bench model stepped once per command.

    .venv/bin/python -m hil.lab.soak [--write]             # 3.6 M ticks (4-5 min on a free core)
    .venv/bin/python -m hil.lab.soak --ticks 200000 --start-tick 60000
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from hil.bench.emulator import Emulator
from hil.host.tick import HostTick
from hil.session.config import open_session

_PAGE = os.sysconf("SC_PAGE_SIZE")
PAGE = Path("docs/measurements/soak.md")
ABOUT = """Lockstep SIL (mechanical bench) over the Danish-seine cycle's first hour, memory (RSS and the
interpreter's allocated blocks), the HOST_CMD tick, the feedback echo and every frame checked as
it goes. `tools/test` (CI) runs it in full in its second lane, after the vcan suite, and fails if
it fails; `tests/faults/test_soak.py` runs 25,000 ticks across the 16-bit wrap in the suite."""


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE


@dataclass
class SoakResult:
    ticks: int                    # ticks run
    start_tick: int
    wall_s: float
    samples: list = field(default_factory=list)     # (tick, rss bytes, allocated blocks)
    tick_mismatches: int = 0      # HOST_CMD Tick decoded by the emulator != k mod 2^16
    echo_mismatches: int = 0      # sampled ticks whose feedback did not answer k - 1
    echo_checks: int = 0
    wraps16: int = 0              # HOST_CMD Tick wrap-arounds seen by the emulator
    host_rejected: dict = field(default_factory=dict)
    bench_rejected: dict = field(default_factory=dict)
    model_steps: int = 0          # the emulator steps once at rest before its first answer
    commands: int = 0
    final_mode: str = ""
    reason: str = ""
    planned: int = 0              # ticks asked for

    def problems(self, rss_limit: int = 4 * 2**20, blocks_limit: int = 50_000) -> list[str]:
        """What fails the soak (none: it passed). It must run every tick asked for with its
        cycle still running at the end (the host's duration is the soak's, so RUN outlasts
        it), check echoes and find none wrong, reject no frame at either end, step the model
        once per command, and keep memory flat: one object leaked per tick would add a block
        a tick (3.6 M over the hour; measured: +164)."""
        out = []
        if self.ticks != self.planned:
            out.append(f"ran {self.ticks:,} of {self.planned:,} ticks")
        if self.final_mode != "RUN":
            out.append(f"ended {self.final_mode} ({self.reason}), not still running")
        if self.echo_checks == 0:
            out.append("no feedback echo checked")
        if self.echo_mismatches or self.tick_mismatches:
            out.append(f"{self.echo_mismatches} echo and {self.tick_mismatches} HOST_CMD Tick "
                       f"mismatches")
        if self.host_rejected or self.bench_rejected:
            out.append(f"frames rejected: host {self.host_rejected}, bench {self.bench_rejected}")
        if self.model_steps != self.commands + 1:
            out.append(f"{self.model_steps:,} model steps for {self.commands:,} commands")
        if self.rss_growth >= rss_limit or abs(self.blocks_growth) >= blocks_limit:
            out.append(f"memory grew: RSS {self.rss_growth / 2**20:+.2f} MB, "
                       f"{self.blocks_growth:+,} blocks")
        return out

    @property
    def rss_growth(self) -> int:
        """RSS at the end minus RSS at the first sample after warm-up."""
        return self.samples[-1][1] - self.samples[1][1] if len(self.samples) > 2 else 0

    @property
    def blocks_growth(self) -> int:
        return self.samples[-1][2] - self.samples[1][2] if len(self.samples) > 2 else 0

    def lines(self) -> list[str]:
        mb = 1 / 2**20
        rss = [s[1] for s in self.samples]
        return [
            f"ticks {self.ticks:,} from k={self.start_tick:,} in {self.wall_s:.0f} s "
            f"({self.ticks / self.wall_s:,.0f} ticks/s, {self.ticks * 1e-3 / self.wall_s:.2f}× real "
            f"time at 1 kHz); ended {self.final_mode} ({self.reason})",
            f"memory: RSS {rss[0] * mb:.1f} MB at start, {rss[1] * mb:.1f} MB after warm-up, "
            f"max {max(rss) * mb:.1f} MB, end {rss[-1] * mb:.1f} MB → growth {self.rss_growth * mb:+.2f} MB; "
            f"allocated blocks growth {self.blocks_growth:+,} over {len(self.samples)} samples",
            f"ticks: HOST_CMD Tick mismatches {self.tick_mismatches}, 16-bit wraps {self.wraps16}, "
            f"feedback answering k-1: {self.echo_checks - self.echo_mismatches}/{self.echo_checks} "
            f"sampled ticks; bench model steps {self.model_steps:,} for {self.commands:,} commands",
            f"frames rejected: host {self.host_rejected or 'none'}, bench {self.bench_rejected or 'none'}",
        ]


def soak(ticks: int, start_tick: int = 0, every: int = 100_000, cycle: str = "danish_seine",
         echo_every: int = 997, progress=None) -> SoakResult:
    """Run ``ticks`` ticks of lockstep SIL starting at host tick ``start_tick``."""
    session = open_session(cycle=cycle, mechanical=True)
    dt = session.settings.dt
    duration = ticks * dt
    host = HostTick(session.settings, session.plant, session.cycle, session.scenario,
                    duration=duration)
    host.supervisor.since = start_tick        # the supervisor counts its start-up from here
    emu = Emulator(session.bench, dt, accept_bench_ctrl=True)
    res = SoakResult(ticks=0, start_tick=start_tick, wall_s=0.0, planned=ticks)
    to_host: list = []
    last_tick16 = None
    gc.collect()
    res.samples.append((start_tick, rss_bytes(), sys.getallocatedblocks()))
    t0 = time.perf_counter()
    end = start_tick + ticks
    k = start_tick
    for k in range(start_tick, end):
        out = host.step(k, to_host)
        answers = []
        for m in out.frames:
            answers += emu.handle(m, k)
            cmd = emu.node.command
            if cmd is not None:
                if cmd.tick != k % 65536:
                    res.tick_mismatches += 1
                if last_tick16 is not None and cmd.tick < last_tick16:
                    res.wraps16 += 1
                last_tick16 = cmd.tick
        answers += emu.release(k)
        to_host = answers
        if k % echo_every == 0 and k - start_tick > 100:
            fb = host.drivers.feedback(k)
            res.echo_checks += 1
            if fb.drive.answered_tick != k - 1 or fb.load.answered_tick != k - 1:
                res.echo_mismatches += 1
        if (k - start_tick + 1) % every == 0:
            res.samples.append((k + 1, rss_bytes(), sys.getallocatedblocks()))
            if progress is not None:
                progress(res, k + 1 - start_tick, time.perf_counter() - t0)
        if host.done:
            break
    res.wall_s = time.perf_counter() - t0
    res.ticks = k + 1 - start_tick
    if res.samples[-1][0] != k + 1:
        res.samples.append((k + 1, rss_bytes(), sys.getallocatedblocks()))
    res.host_rejected = {v.name: n for v, n in host.drivers.receiver.counts.items()
                         if n and v.name != "GOOD"}
    res.bench_rejected = {v.name: n for v, n in emu.node.receiver.counts.items()
                          if n and v.name != "GOOD"}
    res.model_steps = emu.state.k
    res.commands = emu.counts.commands
    res.final_mode, res.reason = host.mode.name, host.reason
    return res


def _positive(text: str) -> int:
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text}: at least one tick")
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.lab.soak", description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=_positive, default=3_600_000)
    ap.add_argument("--start-tick", type=int, default=0)
    ap.add_argument("--every", type=int, default=100_000, help="memory sample interval, ticks")
    ap.add_argument("--cycle", default="danish_seine")
    ap.add_argument("--write", type=Path, nargs="?", const=PAGE, default=None, metavar="PAGE",
                    help=f"also write the figures to PAGE (default {PAGE})")
    args = ap.parse_args(argv)

    def progress(res, done, wall):
        s = res.samples[-1]
        print(f"  {done:>10,} ticks  {wall:7.0f} s  RSS {s[1] / 2**20:7.1f} MB  "
              f"blocks {s[2]:,}", flush=True)

    res = soak(args.ticks, args.start_tick, args.every, args.cycle, progress=progress)
    for line in res.lines():
        print(line)
    problems = res.problems()
    verdict = "soak: " + ("passed" if not problems else "FAILED: " + "; ".join(problems))
    print(verdict)
    if args.write is not None:
        from hil.lab.benchmarks import write_page
        command = " ".join(["python -m hil.lab.soak", *(argv if argv is not None else sys.argv[1:])])
        write_page(args.write, "The one-hour lockstep soak", command,
                   ABOUT + "\n\n" + "\n".join(f"- {line}" for line in res.lines()) + f"\n\n{verdict}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
