"""``hil bench`` and ``hil run`` as two processes on one bus at full speed, measured.

  tools/netns run -- .venv/bin/python -m hil.lab.twoproc [--duration S] [--json FILE]

(Started outside a private namespace, it re-runs itself through tools/netns: the bus is python-
can's udp_multicast on 239.74.163.2, which must never leave loopback.) Steps:

1. ``hil sil`` with the same cycle and scenario: the lockstep reference (no bus, no clock);
2. ``hil bench --bus udp_multicast:... --accept-bench-ctrl`` under SCHED_FIFO (``chrt``) when
   this user may ask for it; waits for its "hil bench: on" line;
3. ``hil run --bus ... --inject``, the real-time host;
4. optionally SIGKILL the emulator (``--kill-bench-after S``) or SIGINT the host
   (``--interrupt-host-after S``) once the host has run S seconds of ticks, and again
   ``--interrupt-again-after S2`` seconds later;
5. SIGINT the emulator, keep its final counts line.

It then reads the run directory and prints: frames lost (a command without its DRIVE_FB and
LOAD_FB answer in the host's log, counted from the log with the DBC, not from the host's own
counters), frames rejected on either side, commands missing from the log, the shaft speed
against ``hil sil`` in % of the ship's rated speed, wake-up lateness and tick compute time,
then one [ok]/[FAIL] line per check (``checks``: SAFE and exit 0, no frame rejected or lost,
every command in the log, compute p99 under 20 % of the tick, shaft within 1 % of rated speed
of ``hil sil``). Exit 0 when all hold, 1 otherwise, 2 when a process did not start.

``--bench-rt`` gives the emulator what ``hil run`` asks for itself (SCHED_FIFO, mlockall, gc
frozen and off), which ``hil bench`` does not do; ``--link-timeout-ticks``/``--watchdog-ms``
loosen the two timeouts for functional runs on a machine with long stalls (tests/twoproc).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from hil.profiles import profiles_dir

ROOT = Path(__file__).resolve().parents[2]   # the checkout: tools/netns, runs/

BUS = "udp_multicast:239.74.163.2"   # python-can's DEFAULT_GROUP_IPv4; see tools/netns
# a process's start (imports, profiles, mlockall) took 44 s here with both cores busy: the
# emulator waits that long for the host's first frame, and twoproc for each process's first line
START_S = 240
NETNS = ROOT / "tools" / "netns"
# ``hil bench`` asks for no real-time treatment itself (its garbage collector stays on: 0.6-4 ms
# pauses); --bench-rt starts it through this, which asks for what ``hil run`` gets
# (SCHED_FIFO, mlockall, frozen and disabled gc) once the imports are done.
BENCH_RT = ("import sys; from hil.cli import main; import hil.commands.bench; "
            "from hil.host.rt import request_realtime; "
            "print('twoproc: emulator', request_realtime(priority=int(sys.argv[1])), flush=True); "
            "sys.exit(main(sys.argv[2:]))")
MODE_RUN = 2                          # hil.host.supervisor.Mode.RUN, the "mode" column
COMPUTE_BUDGET = 0.20                 # target: tick compute p99 under 20 % of the period
SPEED_LIMIT_PCT = 1.0                 # target: shaft within 1 % of rated speed of hil sil


def inside_netns() -> bool:
    return subprocess.run([str(NETNS), "check"], capture_output=True).returncode == 0


def fifo_allowed(prio: int) -> bool:
    """May this process start a child under SCHED_FIFO ``prio`` (root or an rtprio limit)?"""
    if prio <= 0 or not shutil.which("chrt"):
        return False
    return subprocess.run(["chrt", "-f", str(prio), "true"], capture_output=True).returncode == 0


def wait_for_line(path: Path, pattern: str, proc: subprocess.Popen, timeout: float) -> str | None:
    """The first line of ``path`` matching ``pattern``; None if ``proc`` ended or time ran out."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        text = path.read_text(errors="replace") if path.exists() else ""
        found = re.search(pattern, text, re.M)
        if found:
            return found.group(0)
        if proc.poll() is not None:
            return None
        time.sleep(0.02)
    return None


def wait_for_ticks(timing: Path, ticks: float, proc: subprocess.Popen, timeout: float) -> bool:
    """Whether the host recorded ``ticks`` ticks in its timing.csv (one row each, flushed every
    0.5 s) before it ended or ``timeout`` ran out."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if timing.exists() and timing.read_bytes().count(b"\n") - 1 >= ticks:
            return True
        time.sleep(0.02)
    return False


def stop(proc: subprocess.Popen, sig=signal.SIGINT, grace: float = 10.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def host_profile_copy(out: Path, rate: float | None, link_timeout_ticks: int | None) -> Path:
    """profiles/host.yaml with another rate_hz and/or link timeout (the rest as shipped)."""
    import yaml
    data = yaml.safe_load((profiles_dir() / "host.yaml").read_text())
    if rate:
        data["rate_hz"] = rate
    if link_timeout_ticks:
        data["supervisor"]["link_timeout_ticks"] = link_timeout_ticks
    path = out / "host.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# -- the log, read with the DBC (cantools), independently of the host's own counters ---------
@dataclass
class LogFigures:
    commands: int = 0                 # HOST_CMD frames in the log
    ticks_in_order: bool = True       # their Tick counts 0, 1, 2, ... without a gap
    answerable: int = 0               # commands up to the newest one the host drained an answer to
    lost: int = 0                     # ... of which without both DRIVE_FB and LOAD_FB
    late: int = 0                     # answers drained more than one tick after their command
    max_delay_ticks: int = 0          # the latest answer: drained this many ticks after its command
    drive_fb2: int = 0
    rx_ids: list = field(default_factory=list)
    last_rx_tick: int | None = None   # the tick whose drain held the last received frame
    last_rx_time: float | None = None  # its receive timestamp (wall clock, s)
    estop_tick: int | None = None     # the tick that sent the first ESTOP, if any
    estop_time: float | None = None
    last_motor_torque_Nm: float | None = None
    last_load_torque_Nm: float | None = None
    last_drive_state: str | None = None
    estop_last: bool = False


def read_log(path: Path) -> LogFigures:
    """Pair every HOST_CMD with its answers in the host's frame log.

    The host drains at the start of tick j what arrived since tick j-1's commands (the protocol:
    the command doubles as the sync, each controller answers it with one frame), so an answer
    to command j is drained at tick j+1 at the earliest; the log holds what tick j drained
    before tick j's HOST_CMD. The last commands' answers arrive after the host's last drain
    and are not counted as lost.
    """
    import can

    from enps_drivers.dbc import load_protocol

    protocol = load_protocol()        # cantools' own decoding of the bench DBC, not the codec
    HOST_CMD, DRIVE_FB, DRIVE_FB2, LOAD_FB, ESTOP = (protocol.frame(name).frame_id for name in (
        "HOST_CMD", "DRIVE_FB", "DRIVE_FB2", "LOAD_FB", "ESTOP"))
    msg = {i: protocol.by_id(i).message for i in (HOST_CMD, DRIVE_FB, DRIVE_FB2, LOAD_FB)}
    f = LogFigures()
    n = -1                            # index of the last HOST_CMD seen (= the host's tick)
    answered: dict[int, set] = {}
    seen_ids = set()
    last = None
    for m in can.LogReader(str(path)):
        i = m.arbitration_id
        if not m.is_rx:
            if i == ESTOP and f.estop_tick is None:
                f.estop_tick, f.estop_time = n, m.timestamp
            if i == HOST_CMD:
                n += 1
                tick = msg[HOST_CMD].decode(bytes(m.data), decode_choices=False)["Tick"]
                f.ticks_in_order &= tick == n % 65536
            last = i
            continue
        seen_ids.add(i)
        f.last_rx_tick, f.last_rx_time = n + 1, m.timestamp
        if i == DRIVE_FB2:
            f.drive_fb2 += 1
        if i not in (DRIVE_FB, LOAD_FB):
            continue
        values = msg[i].decode(bytes(m.data), decode_choices=True)
        echo = int(values["TickEcho"])
        # the newest command up to tick n with these low 8 bits (TickEcho is 8-bit)
        j = n - ((n - echo) % 256)
        if j < 0:
            continue
        answered.setdefault(j, set()).add(i)
        delay = n + 1 - j
        f.late += delay > 1
        f.max_delay_ticks = max(f.max_delay_ticks, delay)
        if i == LOAD_FB:
            f.last_load_torque_Nm = float(values["LoadTorque"])
        else:
            f.last_drive_state = str(values["State"])
            f.last_motor_torque_Nm = float(values["MotorTorque"])
    f.commands = n + 1
    f.estop_last = last == ESTOP
    # answers to command j are drained at tick j+1 or later, and each controller answers in
    # order: a command is answerable up to the newest one any answer was drained for (on a busy
    # machine the answers to the last few commands arrive after the host's last drain)
    f.answerable = max(answered, default=-1) + 1
    f.lost = sum(1 for j in range(f.answerable) if answered.get(j) != {DRIVE_FB, LOAD_FB})
    f.rx_ids = sorted(seen_ids)
    return f


def compare_with_sil(run_dir: Path, sil_dir: Path, rated_rpm: float) -> dict:
    """Shaft speed of the run against ``hil sil`` over the cycle (RUN rows of both)."""
    from hil.compare import compare
    from hil.results import read_csv

    run, sil = read_csv(run_dir / "signals.csv"), read_csv(sil_dir / "signals.csv")
    run = {k: v[run["mode"] == MODE_RUN] for k, v in run.items()}
    sil = {k: v[sil["mode"] == MODE_RUN] for k, v in sil.items()}
    if not run["t_s"].size:   # the run never reached RUN: nothing to compare
        return {"speed_max_diff_pct_rated": math.nan, "speed_max_diff_at_s": math.nan,
                "speed_rms_diff_pct_rated": math.nan, "compared_s": 0.0,
                "sil_s": float(sil["t_s"].max())}
    figures = compare(sil, run, rated_rpm, t_end=min(run["t_s"].max(), sil["t_s"].max()))
    figures["compared_s"] = float(run["t_s"].max()) if run["t_s"].size else 0.0
    figures["sil_s"] = float(sil["t_s"].max())
    return figures


# -- one measurement -------------------------------------------------------------------------
@dataclass
class Outcome:
    host_exit: int | None = None
    host_stderr: list = field(default_factory=list)
    host_final: str = ""
    bench_line: str = ""
    bench_exit: int | None = None
    bench_log: list = field(default_factory=list)
    bench_fifo: bool = False
    event: str = ""                   # what was done mid-run, if anything
    event_after_s: float | None = None
    event_time: float | None = None   # wall clock (time.time()) of the kill or the SIGINT
    summary: dict = field(default_factory=dict)
    log: dict = field(default_factory=dict)
    sil: dict = field(default_factory=dict)
    rated_rpm: float | None = None
    checks: dict = field(default_factory=dict)


def measure(a: argparse.Namespace) -> Outcome:
    out = a.out.resolve()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    py = [sys.executable, "-m", "hil"]
    common = ["--cycle", a.cycle] + (["--scenario", a.scenario] if a.scenario else [])
    common += ["--duration", f"{a.duration:g}"] if a.duration else []
    host_profile = host_profile_copy(out, a.rate, a.link_timeout_ticks) \
        if a.rate or a.link_timeout_ticks else None
    common += ["--host", str(host_profile)] if host_profile else []
    res = Outcome()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}

    sil_dir = out / "sil"
    if a.sil_from is not None:
        sil_dir = a.sil_from.resolve()
    elif not a.no_sil:
        t = time.perf_counter()
        sil = subprocess.run(py + ["sil", *common, "--out", str(out / "sil"), "--no-figures"]
                             + (["--mechanical"] if a.mechanical else []),
                             capture_output=True, text=True, cwd=ROOT, env=env)
        if sil.returncode not in (0, 1):
            sys.exit(f"twoproc: hil sil failed ({sil.returncode}): {sil.stderr.strip()}")
        print(f"twoproc: hil sil done in {time.perf_counter() - t:.1f} s", flush=True)

    bench_cmd = py + ["bench", "--bus", BUS, "--accept-bench-ctrl", "--idle-exit", str(START_S),
                      "--watchdog-ms", f"{a.watchdog_ms:g}"]
    bench_cmd += ["--host", str(host_profile)] if host_profile else []   # its rate_hz
    bench_cmd += ["--mechanical"] if a.mechanical else []
    res.bench_fifo = fifo_allowed(a.bench_fifo)
    if a.bench_rt:
        bench_cmd = [sys.executable, "-c", BENCH_RT, str(a.bench_fifo if res.bench_fifo else 0),
                     *bench_cmd[3:]]
        prefix = []
    else:
        prefix = (["chrt", "-f", str(a.bench_fifo)] if res.bench_fifo else [])
    prefix += (["taskset", "-c", str(a.bench_cpu)] if a.bench_cpu is not None else [])
    bench_out = out / "bench.out"
    with open(bench_out, "wb") as f:
        bench = subprocess.Popen(prefix + bench_cmd, stdout=f, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, cwd=ROOT, env=env)
    try:
        if wait_for_line(bench_out, r"^hil bench: on .*$", bench, START_S) is None:
            print(bench_out.read_text(), file=sys.stderr)
            sys.exit(2)
        run_cmd = py + ["run", "--bus", BUS, *common, "--inject", "--out", str(out / "run")]
        run_cmd += ["--cpu", str(a.cpu)] if a.cpu is not None else []
        run_cmd += ["--dma-latency"] if a.dma_latency else []
        host_out, host_err = out / "host.out", out / "host.err"
        with open(host_out, "wb") as o, open(host_err, "wb") as e:
            host = subprocess.Popen(run_cmd, stdout=o, stderr=e, stdin=subprocess.DEVNULL,
                                    cwd=ROOT, env=env)
        limit = (a.duration or 1e5) + 120
        if a.kill_bench_after is not None or a.interrupt_host_after is not None:
            if wait_for_line(host_out, r"^hil run: .* Hz", host, START_S) is None:
                host.wait(10)
            else:
                after = a.kill_bench_after if a.kill_bench_after is not None \
                    else a.interrupt_host_after
                # S seconds of the host's ticks, not of the clock: on a busy machine its start
                # (mlockall, the links settling) took more than 5 s after that line
                wait_for_ticks(out / "run" / "timing.csv", after * _rate(a), host, limit)
                res.event_after_s, res.event_time = after, time.time()
                if a.kill_bench_after is not None:
                    res.event = "emulator killed (SIGKILL)"
                    bench.kill()
                else:
                    res.event = "host interrupted (SIGINT)"
                    host.send_signal(signal.SIGINT)
                    if a.interrupt_again_after is not None:
                        time.sleep(a.interrupt_again_after)
                        res.event = "host interrupted twice (SIGINT, SIGINT)"
                        host.send_signal(signal.SIGINT)
        try:
            res.host_exit = host.wait(limit)
        except subprocess.TimeoutExpired:
            res.host_exit = stop(host)
        # leave the emulator its watchdog time: commands stopping must show in its counts
        time.sleep(max(0.5, 3 * a.watchdog_ms / 1e3))
    finally:
        res.bench_exit = stop(bench)
    text = bench_out.read_text(errors="replace")
    res.bench_line = next((ln for ln in text.splitlines() if ln.startswith("hil bench: stopped")), "")
    res.bench_log = [ln.strip() for ln in text.splitlines() if ln.startswith("  tick ")]
    res.host_stderr = host_err.read_text(errors="replace").splitlines()
    res.host_final = next((ln for ln in host_out.read_text().splitlines()
                           if ln.startswith("hil run: ended")), "")
    summary_path = out / "run" / "summary.json"
    if summary_path.exists():
        res.summary = json.loads(summary_path.read_text())
        res.log = asdict(read_log(out / "run" / "frames.blf"))
    if not a.no_sil and res.summary:
        from hil.session.config import open_session
        res.rated_rpm = open_session(cycle=a.cycle).plant.propulsion.rated_speed_rpm
        res.sil = compare_with_sil(out / "run", sil_dir, res.rated_rpm)
    res.checks = checks(res, a)
    return res


def checks(r: Outcome, a: argparse.Namespace) -> dict:
    s, log = r.summary, r.log
    if not s:
        return {"the host wrote summary.json": False}
    rejected = {k: v for k, v in s["frame_counts"].items() if v and k != "GOOD"}
    bench_rejected = re.search(r"rejected frames: (.*)$", r.bench_line)
    c = {
        "no frame rejected by the host": not rejected,
        "every tick's HOST_CMD in the log (one per tick + the final one)":
            log["commands"] == s["ticks"] + 1 and log["ticks_in_order"],
    }
    if not r.event.startswith("emulator killed"):
        c["no frame rejected by the emulator"] = bool(bench_rejected) and \
            bench_rejected.group(1) == "none"
    if not r.event:
        c["run completed SAFE, exit 0"] = r.host_exit == 0 and s["final_mode"] == "SAFE" \
            and s["reason"] == "cycle complete"
        c["no command lost (each answered by DRIVE_FB and LOAD_FB)"] = log["lost"] == 0
        compute = s["scheduler"]["compute_us"]["p99"]
        period_us = 1e6 / _rate(a)
        c[f"compute p99 under {COMPUTE_BUDGET:.0%} of the tick"] = compute < COMPUTE_BUDGET * period_us
        if r.sil:
            c[f"shaft within {SPEED_LIMIT_PCT:g} % of rated speed of hil sil, whole cycle"] = \
                r.sil["speed_max_diff_pct_rated"] < SPEED_LIMIT_PCT and \
                r.sil["compared_s"] >= r.sil["sil_s"] - 0.05
    return c


def _rate(a: argparse.Namespace) -> float:
    """The tick rate of the run: --rate, else the shipped host profile's."""
    if a.rate:
        return a.rate
    import yaml
    return float(yaml.safe_load((profiles_dir() / "host.yaml").read_text())["rate_hz"])


def report(r: Outcome, a: argparse.Namespace) -> None:
    s, log = r.summary, r.log
    how = f"SCHED_FIFO {a.bench_fifo}" if r.bench_fifo else "not real-time"
    how += ", mlockall and gc off (--bench-rt)" if a.bench_rt else ""
    print(f"twoproc: {a.cycle} ({a.scenario or 'no faults'}) on {BUS}, {_rate(a):g} Hz; "
          f"emulator {how}")
    if r.event:
        print(f"  {r.event} {r.event_after_s:g} s into the run")
    print(f"  host: exit {r.host_exit}; {r.host_final or ' / '.join(r.host_stderr) or 'no final line'}")
    print(f"  emulator: {r.bench_line or 'no final line'} (exit {r.bench_exit})")
    if not s:
        print("  no summary.json: the host did not get far")
        return
    sch = s["scheduler"]
    lat, comp = sch["lateness_us"], sch["compute_us"]
    print(f"  ticks {s['ticks']:,}; missed deadlines {sch['missed_deadlines']} in {sch['stalls']} "
          f"stalls; realtime: {s['realtime']}")
    print(f"  wake-up lateness µs: p50 {lat['p50']:.1f}  p99 {lat['p99']:.1f}  "
          f"p99.9 {lat['p99.9']:.1f}  max {lat['max']:.0f}")
    print(f"  tick compute µs: p50 {comp['p50']:.1f}  p99 {comp['p99']:.1f}  max {comp['max']:.0f} "
          f"(p99 = {comp['p99'] / (1e4 / _rate(a)):.1f} % of the tick)")
    if "response_us" in sch:
        rsp = sch["response_us"]
        print(f"  of which wake-up to commands on the bus µs: p50 {rsp['p50']:.1f}  "
              f"p99 {rsp['p99']:.1f}  max {rsp['max']:.0f}")
    print(f"  log: {log['commands']:,} HOST_CMD (ticks in order: {log['ticks_in_order']}); "
          f"{log['answerable']:,} answerable, lost {log['lost']}, answered late {log['late']} "
          f"(latest {log['max_delay_ticks']} ticks after its command); "
          f"DRIVE_FB2 {log['drive_fb2']:,}; host frame counts {s['frame_counts']}")
    if r.sil:
        print(f"  shaft vs hil sil: max {r.sil['speed_max_diff_pct_rated']:.4f} % "
              f"(at {r.sil['speed_max_diff_at_s']:.2f} s), rms {r.sil['speed_rms_diff_pct_rated']:.4f} % "
              f"of rated {r.rated_rpm:g} rpm, over {r.sil['compared_s']:.2f} of "
              f"{r.sil['sil_s']:.2f} s")
    for name, ok in r.checks.items():
        print(f"  [{'ok' if ok else 'FAIL'}] {name}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cycle", default="maneuver_120s")
    p.add_argument("--scenario", default="open_phase_1")
    p.add_argument("--duration", type=float, default=None, help="seconds of cycle (default: all)")
    p.add_argument("--rate", type=float, default=None,
                   help="tick rate, Hz (default: profiles/host.yaml, 1 kHz); another rate runs "
                        "both processes on a copy of the host profile")
    p.add_argument("--mechanical", action="store_true", help="ideal torque loops (bench and sil)")
    p.add_argument("--link-timeout-ticks", type=int, default=None, metavar="N",
                   help="host profile copy with this controller timeout (default: as shipped, 3)")
    p.add_argument("--watchdog-ms", type=float, default=100.0,
                   help="the emulator's command watchdog (hil bench's default: 100 ms)")
    p.add_argument("--bench-fifo", type=int, default=70, metavar="PRIO",
                   help="run the emulator under chrt -f PRIO when allowed (0: never)")
    p.add_argument("--bench-rt", action="store_true",
                   help="start the emulator with SCHED_FIFO, mlockall and the gc off (BENCH_RT)")
    p.add_argument("--bench-cpu", type=int, default=None, help="pin the emulator (taskset)")
    p.add_argument("--cpu", type=int, default=None, help="pin the host (hil run --cpu)")
    p.add_argument("--dma-latency", action="store_true", help="hil run --dma-latency")
    p.add_argument("--kill-bench-after", type=float, default=None, metavar="S")
    p.add_argument("--interrupt-host-after", type=float, default=None, metavar="S")
    p.add_argument("--interrupt-again-after", type=float, default=None, metavar="S",
                   help="a second SIGINT this long after the first (stop at once)")
    p.add_argument("--no-sil", action="store_true", help="skip the hil sil reference")
    p.add_argument("--sil-from", type=Path, default=None, metavar="DIR",
                   help="compare with this earlier hil sil run directory (same cycle, scenario, "
                        "model) instead of running it again")
    p.add_argument("--out", type=Path, default=ROOT / "runs" / "twoproc")
    p.add_argument("--json", type=Path, default=None, help="write the figures here")
    a = p.parse_args(argv)
    if not inside_netns():
        os.execv(str(NETNS), [str(NETNS), "run", "--", sys.executable, "-m", "hil.lab.twoproc",
                              *(argv if argv is not None else sys.argv[1:])])
    if a.kill_bench_after is not None or a.interrupt_host_after is not None:
        a.no_sil = True
    r = measure(a)
    report(r, a)
    if a.json:
        a.json.write_text(json.dumps(asdict(r), indent=1, default=str))
    return 0 if r.checks and all(r.checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
