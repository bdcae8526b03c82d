"""Wake-up lateness of hil.host.scheduler against Debian's cyclictest, side by side, one run.

For each rate (1 kHz, 5 kHz) and each load (idle; the other CPU busy-looping), it runs, one
after the other on the same CPU for the same duration:

- ours: a fresh Python process with the real-time grants it can get (SCHED_FIFO 80, pinned,
  mlockall, gc frozen, optionally /dev/cpu_dma_latency=0), sleep-then-spin, and in each tick
  the host's own work of ``hil run`` (HostTick.step on a lockstep trace's feedback, then the
  recording; bus I/O is what it leaves out) or --compute dummy / MODULE:FUNC;
- cyclictest -m -p 80 -t1 -a CPU -i INTERVAL -l N -q -h MAX (its histogram gives percentiles);

and prints one table (what, ours, cyclictest, ratio ours/cyclictest) plus compute time against
the tick budget; --json FILE writes every figure. Needs root for SCHED_FIFO; without cyclictest
(apt-get install -y rt-tests) only our column is filled.

    sudo .venv/bin/python -m hil.lab.bench_timing                 # ~20 s per case, 8 cases
    sudo .venv/bin/python -m hil.lab.bench_timing --quick --json /tmp/timing.json

--bus-roundtrip measures instead a python-can udp_multicast round trip between two processes at
1 kHz; it refuses to run outside tools/netns (packets must not leave the machine):

    tools/netns run -- .venv/bin/python -m hil.lab.bench_timing --bus-roundtrip
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hil.host import rt
from hil.host.scheduler import Scheduler
from hil.host.timing import nearest_rank

MULTICAST_GROUP = "239.74.163.2"  # python-can UdpMulticastBus.DEFAULT_GROUP_IPv4


# ---- the dummy tick ------------------------------------------------------------------------

def dummy_tick(k: int) -> float:
    """About the work of a host tick in pure Python: two 39-term polynomials, a few steps."""
    j = 0.5 + 0.4 * math.sin(k * 1e-3)
    kt = kq = 0.0
    for i in range(39):  # Wageningen KT/KQ polynomials have 39 and 47 terms
        term = 0.01 * (i + 1) * j ** (i % 4)
        kt += term
        kq += term * 0.1
    v = 5.0
    for _ in range(10):  # an Euler sub-step loop
        v += 1e-4 * (kt * 3.7e4 - 270.0 * v * v) / 3.51e5
    return kt + kq + v


class HostTickLoad:
    """The host's own work in one tick of ``hil run``, bus I/O aside: ``HostTick.step`` on the
    feedback a lockstep trace recorded for that tick, then the recording HostRuntime does (the
    tick's frames to a BLF file, the signals.csv and timing.csv rows), into a temporary folder."""

    def __init__(self, trace: Path):
        import tempfile

        import can

        from hil.host.runtime import TIMING_COLUMNS
        from hil.host.tick import HOST_COLUMNS, HostTick
        from hil.record import CsvStream, FrameRecorder
        from hil.replay.runinfo import run_info
        from hil.replay.ticks import Wire, group_ticks

        s = run_info(trace).session
        self.host = HostTick(s.settings, s.plant, s.cycle, s.scenario)
        # the feedback the host drained before each HOST_CMD, grouped as replay groups it
        self.groups = [g.drained for g in group_ticks(can.LogReader(str(trace)), Wire())]
        out = Path(tempfile.mkdtemp(prefix="bench-timing-"))
        self.frames = FrameRecorder(out / "frames.blf")
        self.signals = CsvStream(out / "signals.csv", HOST_COLUMNS)
        self.timing = CsvStream(out / "timing.csv", TIMING_COLUMNS, fmt="%.1f")
        self.n = 0

    def __call__(self, k: int) -> None:
        n = self.n
        drained = self.groups[n % len(self.groups)]
        out = self.host.step(n, drained)
        for m in drained:
            self.frames.write(m, True)
        for m in out.frames:
            self.frames.write(m, False)
        if out.row is not None:
            self.signals.write(out.row)
        self.timing.write((n, k, 0.0, 0.0, 0.0))
        self.n = n + 1


def load_compute(spec: str | None):
    if not spec or spec == "dummy":
        return dummy_tick
    if spec.startswith("host:"):
        return HostTickLoad(Path(spec[5:]))
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


# ---- our side: one worker process per case --------------------------------------------------

def worker(rate: float, seconds: float, cpu: int, dma: bool, spin_us: float, compute: str | None,
           priority: int) -> dict:
    tick = load_compute(compute)
    grants = rt.request_realtime(priority=priority, cpu=cpu, dma_latency=dma)
    try:
        sched = Scheduler(rate, spin_ns=int(spin_us * 1e3), fifo=grants.fifo)
        n = int(seconds * rate)
        for _ in range(n):
            k, _late = sched.wait_next()
            tick(k)
        sched.stop()
        st = sched.stats()
    finally:
        rt.release(grants)

    def us(s) -> dict:
        return {"p50": s.p50 / 1e3, "p99": s.p99 / 1e3, "p99.9": s.p999 / 1e3,
                "max": s.max / 1e3, "count": s.count}

    return {"grants": grants.line(), "spinning": st.spinning, "spin_us": st.spin_ns / 1e3,
            "ticks": st.ticks, "missed": st.missed, "overruns": st.overruns,
            "stalls": st.stalls,
            "lateness_us": us(st.lateness), "compute_us": us(st.compute),
            "report": st.lines()}


def steal_ticks(cpu: int) -> int:
    """Time the hypervisor gave this vCPU to someone else, in USER_HZ ticks (/proc/stat)."""
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith(f"cpu{cpu} "):
                return int(line.split()[8])
    return 0


def with_steal(cpu: int, run) -> dict:
    before = steal_ticks(cpu)
    result = run()
    result["steal_ms"] = (steal_ticks(cpu) - before) * 1000 / os.sysconf("SC_CLK_TCK")
    return result


def run_ours(rate, seconds, cpu, dma, spin_us, compute, priority) -> dict:
    cmd = [sys.executable, "-m", "hil.lab.bench_timing", "--_worker", json.dumps(
        [rate, seconds, cpu, dma, spin_us, compute, priority])]

    def run() -> dict:
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        return json.loads(out.strip().splitlines()[-1])
    return with_steal(cpu, run)


# ---- cyclictest -----------------------------------------------------------------------------

def run_cyclictest(interval_us: int, seconds: float, cpu: int, dma: bool,
                   hist_max_us: int = 20_000) -> dict:
    loops = int(seconds * 1e6 / interval_us)
    cmd = ["cyclictest", "-m", "-p", "80", "-t1", "-a", str(cpu), "-i", str(interval_us),
           "-l", str(loops), "-q", "-h", str(hist_max_us)]
    if not dma:
        cmd.append("--laptop")  # do not hold /dev/cpu_dma_latency
    before = steal_ticks(cpu)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    steal_ms = (steal_ticks(cpu) - before) * 1000 / os.sysconf("SC_CLK_TCK")
    counts = np.zeros(hist_max_us, dtype=np.int64)
    overflow, top = 0, None
    for line in out.splitlines():
        if line.startswith("# Histogram Overflows:"):
            overflow = int(line.split(":")[1].split()[0])
        elif line.startswith("# Max Latencies:"):
            top = int(line.split(":")[1].split()[0])
        elif line and line[0].isdigit():
            us, count = line.split()[:2]
            if int(us) < hist_max_us:
                counts[int(us)] = int(count)
    # Expand the µs histogram to samples (a few hundred thousand ints at most).
    samples = np.repeat(np.arange(hist_max_us), counts)
    if overflow:
        samples = np.concatenate([samples, np.full(overflow, top or hist_max_us)])
    figures = {name: float(nearest_rank(samples, q))
               for name, q in (("p50", 50), ("p99", 99), ("p99.9", 99.9))}
    figures["max"] = float(top if top is not None else samples.max())
    figures["count"] = int(len(samples))
    # cyclictest, like our scheduler, skips the periods a long stall swallowed: count the
    # wake-ups late by a period or more, the analogue of our "stalls".
    stalls = int((samples >= interval_us).sum())
    return {"cmd": " ".join(cmd), "lateness_us": figures, "stalls": stalls,
            "steal_ms": steal_ms}


# ---- load -----------------------------------------------------------------------------------

def start_load(cpu: int) -> subprocess.Popen:
    code = f"import os\nos.sched_setaffinity(0, {{{cpu}}})\nwhile True:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", code])


def stop_load(proc: subprocess.Popen) -> None:
    proc.kill()
    proc.wait()


# ---- report ---------------------------------------------------------------------------------

def table(cases: list[dict]) -> list[str]:
    rows = [f"{'case':<22}{'lateness µs':>12}{'ours':>10}{'cyclictest':>12}{'ratio':>8}"]
    for case in cases:
        ours, cyc = case["ours"]["lateness_us"], (case.get("cyclictest") or {}).get("lateness_us")
        for name in ("p50", "p99", "p99.9", "max"):
            c = cyc[name] if cyc else float("nan")
            ratio = ours[name] / c if cyc and c > 0 else float("nan")
            rows.append(f"{case['name']:<22}{name:>12}{ours[name]:>10.1f}{c:>12.0f}{ratio:>8.2g}")
        o = case["ours"]
        c_stalls = case["cyclictest"]["stalls"] if cyc else float("nan")
        rows.append(f"{case['name']:<22}{'stalls':>12}{o['stalls']:>10d}{c_stalls:>12}"
                    f"   (ours: {o['missed']} ticks missed, {o['overruns']} overruns)")
        c_steal = case["cyclictest"]["steal_ms"] if cyc else float("nan")
        rows.append(f"{case['name']:<22}{'steal ms':>12}{o['steal_ms']:>10.0f}{c_steal:>12.0f}")
        com = o["compute_us"]
        rows.append(f"{case['name']:<22}{'compute µs':>12}   p50 {com['p50']:.1f}  "
                    f"p99 {com['p99']:.1f}  max {com['max']:.0f}  of {1e6 / case['rate']:.0f}")
    return rows


def bench(args) -> int:
    cpus = sorted(os.sched_getaffinity(0))
    cpu = cpus[-1] if args.cpu is None else args.cpu
    load_cpu = next((c for c in cpus if c != cpu), None) if args.load_cpu is None else args.load_cpu
    seconds = 3.0 if args.quick else args.duration
    have_cyclictest = shutil.which("cyclictest") is not None and not args.no_cyclictest
    if not have_cyclictest and not args.no_cyclictest:
        print("cyclictest not found (apt-get install -y rt-tests): our column only",
              file=sys.stderr)
    loads = ["idle"] + (["loaded"] if load_cpu is not None else [])
    if args.compute == "host":   # one lockstep trace long enough for the fastest case
        import tempfile

        from hil.lab.bench_replay import make_trace
        trace_s = seconds * max(args.rates) / 1000 + 1
        trace = make_trace(Path(tempfile.mkdtemp(prefix="bench-timing-")) / "sil", trace_s,
                           "maneuver_120s" if trace_s <= 120 else "danish_seine")
        args.compute = f"host:{trace}"
    cases = []
    for rate in args.rates:
        for load in loads:
            name = f"{rate / 1000:g} kHz {load}"
            print(f"running {name}: {seconds:g} s each ...", file=sys.stderr, flush=True)
            proc = start_load(load_cpu) if load == "loaded" else None
            try:
                if proc:
                    time.sleep(0.2)
                ours = run_ours(rate, seconds, cpu, args.dma_latency, args.spin_us,
                                args.compute, 80)
                cyc = (run_cyclictest(round(1e6 / rate), seconds, cpu, args.dma_latency)
                       if have_cyclictest else None)
                plain = (run_ours(rate, seconds, cpu, False, args.spin_us, args.compute, 0)
                         if args.sleep_only else None)
            finally:
                if proc:
                    stop_load(proc)
            cases.append({"name": name, "rate": rate, "load": load, "ours": ours,
                          "cyclictest": cyc, "sleep_only": plain})
    header = (f"bench_timing {time.strftime('%Y-%m-%d %H:%M')} on {os.uname().nodename} "
              f"({os.cpu_count()} CPUs, {os.uname().release}); {seconds:g} s per case, cpu {cpu}"
              f", load on cpu {load_cpu}, dma_latency {'on' if args.dma_latency else 'off'}")
    print(header)
    print(cases[0]["ours"]["grants"])
    print("\n".join(table(cases)))
    for case in cases:
        if case["sleep_only"]:
            s = case["sleep_only"]
            lat = s["lateness_us"]
            print(f"{case['name']:<22} sleep only, no FIFO: p50 {lat['p50']:.1f} p99 "
                  f"{lat['p99']:.1f} p99.9 {lat['p99.9']:.1f} max {lat['max']:.0f} µs, "
                  f"missed {s['missed']} ({s['grants']})")
    if args.json:
        Path(args.json).write_text(json.dumps({"header": header, "cases": cases}, indent=1))
    return 0


# ---- two-process bus round trip (inside tools/netns only) ----------------------------------

def in_private_netns() -> str | None:
    """None if this process is in a loopback-only namespace other than init's, else why not."""
    import socket
    links = sorted(name for _, name in socket.if_nameindex())  # this namespace (sysfs is not)
    if links != ["lo"]:
        return f"interfaces other than lo: {links}"
    try:
        if os.readlink("/proc/self/ns/net") == os.readlink("/proc/1/ns/net"):
            return "in the machine's network namespace"
    except OSError:
        pass
    return None


def roundtrip_ids() -> tuple[int, int]:
    """The round trip's frame IDs, the bench DBC's: a HOST_CMD out, a DRIVE_FB back."""
    from enps_drivers.dbc import load_protocol

    protocol = load_protocol()
    return protocol.frame("HOST_CMD").frame_id, protocol.frame("DRIVE_FB").frame_id


def echo_node(seconds: float) -> None:
    import can
    command, answer = roundtrip_ids()
    with can.Bus(interface="udp_multicast", channel=MULTICAST_GROUP) as bus:
        print("ready", flush=True)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = bus.recv(timeout=0.1)
            if msg is not None and msg.arbitration_id == command:
                bus.send(can.Message(arbitration_id=answer, data=msg.data, is_extended_id=False))


def bus_roundtrip(frames: int) -> int:
    why = in_private_netns()
    if why:
        print(f"bench_timing: refusing udp_multicast outside tools/netns: {why}", file=sys.stderr)
        return 2
    import can
    command, answer = roundtrip_ids()
    echo = subprocess.Popen([sys.executable, "-m", "hil.lab.bench_timing", "--_echo",
                             str(frames / 1000 + 5)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout.readline().strip() == "ready"
        grants = rt.request_realtime(priority=80, cpu=None)
        rtt = np.zeros(frames, dtype=np.int64)
        lost = 0
        with can.Bus(interface="udp_multicast", channel=MULTICAST_GROUP) as bus:
            sched = Scheduler(1000, spin=False)  # the tick blocks in recv, no spinning
            for i in range(frames):
                k, _ = sched.wait_next()
                payload = k.to_bytes(4, "little")
                t1 = time.perf_counter_ns()
                bus.send(can.Message(arbitration_id=command, data=payload, is_extended_id=False))
                while True:  # our own datagram loops back too: wait for the echo's
                    msg = bus.recv(timeout=0.0008)
                    if msg is None:
                        lost += 1
                        rtt[i] = -1
                        break
                    if msg.arbitration_id == answer and bytes(msg.data) == payload:
                        rtt[i] = time.perf_counter_ns() - t1
                        break
        rt.release(grants)
    finally:
        echo.kill()
        echo.wait()
    ok = np.sort(rtt[rtt >= 0]) / 1e3
    print(grants.line())
    print(f"udp_multicast round trip, {frames} frames at 1 kHz, two processes: "
          f"p50 {nearest_rank(ok, 50):.0f} µs  p99 {nearest_rank(ok, 99):.0f} µs  "
          f"max {ok[-1]:.0f} µs; no echo within 0.8 ms: {lost}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--duration", type=float, default=20.0, help="seconds per case (20)")
    p.add_argument("--quick", action="store_true", help="3 s per case")
    p.add_argument("--rates", type=float, nargs="+", default=[1000.0, 5000.0])
    p.add_argument("--cpu", type=int, help="CPU to measure on (default: the last one)")
    p.add_argument("--load-cpu", type=int, help="CPU to busy-loop in the loaded case")
    p.add_argument("--spin-us", type=float, default=200.0, help="spin window (200 µs)")
    p.add_argument("--compute", default="host",
                   help="the tick's work: 'host' (HostTick.step on a lockstep trace, and the "
                        "recording: the default), 'dummy' (a ~15 µs loop) or MODULE:FUNC called "
                        "with the tick index")
    p.add_argument("--dma-latency", action=argparse.BooleanOptionalAction, default=True,
                   help="hold /dev/cpu_dma_latency=0 in both (cyclictest's default; on)")
    p.add_argument("--sleep-only", action="store_true",
                   help="also run ours without SCHED_FIFO (sleep only, timer slack 1 ns)")
    p.add_argument("--no-cyclictest", action="store_true")
    p.add_argument("--json", metavar="FILE", help="write every figure as JSON")
    p.add_argument("--bus-roundtrip", type=int, nargs="?", const=1000, metavar="FRAMES",
                   help="udp_multicast round trip instead (inside tools/netns only)")
    p.add_argument("--_worker", help=argparse.SUPPRESS)
    p.add_argument("--_echo", type=float, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args._worker:
        print(json.dumps(worker(*json.loads(args._worker))))
        return 0
    if args._echo:
        echo_node(args._echo)
        return 0
    if args.bus_roundtrip:
        return bus_roundtrip(args.bus_roundtrip)
    return bench(args)


if __name__ == "__main__":
    sys.exit(main())
