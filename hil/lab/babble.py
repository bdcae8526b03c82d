"""A babbling node: a stranger on the bench bus flooding it with garbage, and the side-by-side
measurement of what that costs the host.

The flood mixes frames of IDs the bench protocol does not use with frames of the IDs the host
consumes (DRIVE_FB, DRIVE_FB2, LOAD_FB) carrying random payloads and random DLCs, at up to the
bus's saturation rate: bit rate / worst-case frame length (enps_drivers.busload.frame_bits; 7,407
frames/s of 8 bytes at 1 Mbit/s). On a real CAN bus a babbler cannot exceed that, and the
frames the host needs still get their share of the bus only if their IDs win arbitration; on
udp_multicast or vcan nothing limits the rate, so ``--fps`` can go beyond.

    python -m hil.lab.babble --bus SPEC [--fps N] [--seconds S] [--seed N] [--log sent.txt]
        flood the bus (the babbler process)
    python -m hil.lab.babble --side-by-side [--bus SPEC] [--rate HZ] [--seconds S] [--rounds N]
        run ``hil bench`` + ``hil run`` (1 kHz by default) without and with a babbler, in
        turns, and print missed deadlines, lateness, rejected frames and garbage values used

The side-by-side mode needs a bus other processes share: udp_multicast inside tools/netns
(the default: ``tools/netns run -- .venv/bin/python -m hil.lab.babble --side-by-side``) or
socketcan:vcan0 (``tools/vcan run -- .venv/bin/python -m hil.lab.babble --side-by-side --bus
socketcan:vcan0 --rate 200 --no-rt --link-timeout-ticks 100 --babbler-idle``; the guest is
slow and has one CPU: a reduced rate, no SCHED_FIFO spin, a looser link timeout, and the
babbler at SCHED_IDLE, as a node with its own CPU would be). On this VM the two-process
run needs ``--link-timeout-ticks 50`` too (emulator answers up to 22 ticks late in stalls).

"Garbage values used" counts the host's good frames that are byte for byte a frame the babbler
sent (it logs them): frames the reception rules accepted although the bench never sent them.
Random payloads pass the E2E profile 1 checks at a small, computable rate (CRC-8: 1/256, then
the value ranges, the alive counter); the receiver's TickEcho rule then takes only those naming
a command sent within the link timeout and newer than the last one answered (IMPLAUSIBLE_ECHO),
and the plausibility rules those whose values the bench cannot report (IMPLAUSIBLE_VALUE: a
speed step the shaft's inertia forbids, a load torque that is not kΦ times its current...);
see tests/faults/test_babble.py.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can

from enps_drivers.busload import frame_bits
from enps_drivers.dbc import load_protocol
from enps_drivers.host import HostDrivers
from enps_drivers.receiver import Verdict
from hil.profiles import profiles_dir

ROOT = Path(__file__).resolve().parents[2]   # the checkout: the processes' working directory

MULTICAST = "udp_multicast:239.74.163.2"   # python-can's default IPv4 group (tools/netns)
BITRATE = 1_000_000                        # the protocol's default bit rate


def saturation_fps(bitrate: int = BITRATE) -> float:
    """8-byte standard frames per second that fill the bus (worst-case stuffing)."""
    return bitrate / frame_bits(8)


def consumed_ids() -> tuple[int, ...]:
    d = HostDrivers()
    return tuple(sorted({d.codec[f].frame_id for f in d.drive.frames + d.load.frames}))


class Babbler:
    """Garbage frames from a seeded generator. ``consumed_share`` of them use the IDs the host
    consumes (random payload, a random DLC one time in four); the rest use IDs the bench
    protocol does not know. ``sent`` keeps (id, payload) of each, to find any the host used."""

    def __init__(self, seed: int = 1, consumed_share: float = 0.5, keep: bool = True):
        self.rng = random.Random(seed)
        self.targets = consumed_ids()
        known = {f.frame_id for f in load_protocol().frames}
        self.others = [i for i in range(0x800) if i not in known]
        self.share = consumed_share
        self.keep = keep
        self.sent: set[tuple[int, bytes]] = set()
        self.count = 0
        self.count_consumed = 0

    def frame(self) -> can.Message:
        rng = self.rng
        if rng.random() < self.share:
            frame_id = rng.choice(self.targets)
            self.count_consumed += 1
        else:
            frame_id = rng.choice(self.others)
        dlc = 8 if rng.random() < 0.75 else rng.randrange(0, 9)
        data = rng.randbytes(dlc)
        self.count += 1
        if self.keep:
            self.sent.add((frame_id, data))
        return can.Message(arbitration_id=frame_id, data=data, dlc=dlc, is_extended_id=False,
                           check=False)

    def burst(self, n: int) -> list[can.Message]:
        return [self.frame() for _ in range(n)]


# ----------------------------------------------------------------------------------------------
def flood(bus_spec: str, fps: float, seconds: float | None, seed: int, log: Path | None,
          share: float = 0.5) -> int:
    """The babbler process: ``fps`` frames per second in 1 ms bursts until killed or done."""
    from enps_drivers.bus import open_bus

    babbler = Babbler(seed, consumed_share=share, keep=log is not None)
    stop = time.monotonic() + seconds if seconds else None
    owed = 0.0
    errors = 0
    t_next = time.monotonic()
    with open_bus(bus_spec) as bus:
        print(f"babble: {fps:.0f} frames/s on {bus_spec}", flush=True)
        try:
            while stop is None or time.monotonic() < stop:
                owed += fps * 1e-3
                n, owed = int(owed), owed - int(owed)
                for m in babbler.burst(n):
                    try:
                        bus.send(m)
                    except can.CanError:
                        errors += 1  # a full TX queue: a real babbler loses frames too
                t_next += 1e-3
                delay = t_next - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    t_next = time.monotonic()
        except KeyboardInterrupt:
            pass
        finally:
            if log is not None:
                log.write_text("".join(f"{i:03X} {d.hex()}\n" for i, d in sorted(babbler.sent)))
    print(f"babble: sent {babbler.count:,} frames ({babbler.count_consumed:,} on consumed IDs), "
          f"{errors} send errors", flush=True)
    return 0


def read_sent(path: Path) -> set[tuple[int, bytes]]:
    out = set()
    for line in path.read_text().splitlines():
        ident, _, data = line.partition(" ")
        out.add((int(ident, 16), bytes.fromhex(data)))
    return out


def run_drivers(run: Path) -> HostDrivers:
    """Fresh host drivers with the reception rules a run's host had (from the profiles its
    manifest keeps)."""
    from hil.host.tick import host_drivers
    from hil.session.config import session_from_manifest

    manifest = run / "manifest.json"
    return host_drivers(session_from_manifest(json.loads(manifest.read_text()),
                                              str(manifest)).settings)


def garbage_used(frames_log: Path, sent: set[tuple[int, bytes]],
                 drivers: HostDrivers) -> tuple[int, int]:
    """(good frames of the host that the babbler sent, good frames) by classifying the host's
    received frames again with ``drivers``, fresh, that have the host's reception rules
    (:func:`run_drivers`), tick by tick as its recording holds
    them: the frames it drained at tick k, then its HOST_CMD of tick k (noted as sent after the
    drain, as the host tick does: the answers' plausibility depends on the commands sent).

    Not hil.replay.ticks: it pairs answers with commands by their TickEcho and moves a frame
    echoing a command not yet sent to a later drain, which garbage echoes do at random."""
    from hil.replay.ticks import Wire

    wire = Wire(drivers.mapping)
    used = good = 0
    drained: list = []
    k = None

    def classify(at: int) -> None:
        nonlocal used, good
        for msg in drained:
            if drivers.receive(msg, at) is Verdict.GOOD:
                good += 1
                used += (msg.arbitration_id, bytes(msg.data)) in sent
        drained.clear()

    for msg in can.LogReader(str(frames_log)):
        if msg.is_rx:
            drained.append(msg)
            continue
        tick = wire.command_tick(msg) if msg.arbitration_id == wire.cmd_id else None
        if tick is None:
            continue                      # ESTOP, BENCH_CTRL: no tick
        k = tick if k is None else k + (tick - k) % wire.tick_mod
        classify(k)
        drivers.note_sent(k)
    classify(k + 1 if k is not None else 0)
    return used, good


def residual(seconds: float, per_tick: int, seed: int, rate: float = 1000.0,
             link_timeout_ticks: int | None = None) -> int:
    """What the reception rules let through of garbage whose CRC passed, measured on a running
    bench: the host tick and the emulator in lockstep (the maneuver cycle, mechanical bench),
    ``per_tick`` random frames on the consumed IDs among each tick's answers, their CRC set
    right (random payloads pass it 1 time in 256). Run twice with the same garbage, side by
    side: without the plausibility rules and with them."""
    from dataclasses import replace

    from hil.bench.emulator import Emulator
    from hil.host.tick import HostTick
    from hil.session.config import open_session

    with tempfile.TemporaryDirectory(prefix="babble-") as tmp:
        host_yaml = _host_profile(Path(tmp), rate, link_timeout_ticks)
        session = open_session(host=str(host_yaml), duration=seconds, mechanical=True)
    codec = HostDrivers().codec
    ids = consumed_ids()
    print(f"residual: {per_tick} random frames a tick on {', '.join(f'0x{i:03X}' for i in ids)}, "
          f"CRC set right, {seconds:g} s of the maneuver cycle at "
          f"{1 / session.settings.dt:g} Hz, link timeout "
          f"{session.settings.supervisor.link_timeout_ticks} ticks")
    for label, settings in (("without plausibility", replace(session.settings, plausibility=())),
                            ("with plausibility", session.settings)):
        rng = random.Random(seed)
        host = HostTick(settings, session.plant, session.cycle, session.scenario, inject=False)
        emu = Emulator(session.bench, settings.dt)
        taken = dict.fromkeys(ids, 0)
        garbage: set[int] = set()
        real_receive = host.drivers.receive

        def receive(msg, k):
            verdict = real_receive(msg, k)
            if verdict is Verdict.GOOD and id(msg) in garbage:
                taken[msg.arbitration_id] += 1
            return verdict
        host.drivers.receive = receive
        to_host: list = []
        sent = 0
        for k in range(round((seconds + 10.0) / settings.dt)):   # start-up and stop included
            out = host.step(k, to_host)
            garbage.clear()
            to_host = []
            for m in out.frames:
                to_host += emu.handle(m, k)
            if host.k_run is not None:
                for _ in range(per_tick):
                    frame_id = rng.choice(ids)
                    data = bytearray(rng.randbytes(8))
                    data[0] = codec.by_id[frame_id].crc(bytes(data))   # byte 0: bench.dbc
                    m = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
                                    check=False)
                    garbage.add(id(m))
                    to_host.insert(rng.randrange(len(to_host) + 1), m)
                    sent += 1
            if host.done:
                break
        used = sum(taken.values())
        counts = {v.name: n for v, n in host.drivers.receiver.counts.items() if n}
        print(f"{label}: {used} of {sent:,} taken ({used / max(sent, 1):.2e}; "
              f"{', '.join(f'0x{i:03X} {n}' for i, n in taken.items())}); host ended "
              f"{host.mode.name}: {host.reason}; classes {counts}")
    return 0


# ----------------------------------------------------------------------------------------------
def _hil() -> list[str]:
    return [sys.executable, "-m", "hil"]


def _host_profile(tmp: Path, rate: float, link_timeout_ticks: int | None = None,
                  flush_interval_s: float | None = None) -> Path:
    text = (profiles_dir() / "host.yaml").read_text(encoding="utf-8")
    lines = [f"rate_hz: {rate:g}" if line.startswith("rate_hz:") else line
             for line in text.splitlines()]
    for key, value in (("link_timeout_ticks", link_timeout_ticks),
                       ("flush_interval_s", flush_interval_s)):
        if value:
            lines = [f"  {key}: {value:g}" if line.strip().startswith(f"{key}:") else line
                     for line in lines]
    path = tmp / "host.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _wait_line(proc_log: Path, text: str, timeout: float = 120.0) -> None:
    """Wait for ``text`` in a log (``hil bench`` compiles its kernel before it says it is on)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc_log.exists() and text in proc_log.read_text(errors="replace"):
            return
        time.sleep(0.05)
    raise RuntimeError(f"timed out waiting for {text!r} in {proc_log}:\n"
                       f"{proc_log.read_text(errors='replace') if proc_log.exists() else ''}")


def one_run(tmp: Path, bus: str, rate: float, seconds: float, babble_fps: float | None,
            seed: int, cpus: tuple[str, str] | None, share: float = 0.5,
            link_timeout_ticks: int | None = None, rt: bool = True,
            host_timeout: float | None = None, flush_interval_s: float | None = None,
            babbler_idle: bool = False) -> dict:
    """hil bench + hil run (+ a babbler): the host's summary and what it used.
    ``link_timeout_ticks`` replaces the host profile's (None: the shipped one); ``rt=False``
    runs bench and host without SCHED_FIFO (a one-CPU guest: a real-time spin there starves
    the other processes); ``host_timeout``: wall seconds ``hil run`` may take (default: the
    run plus 60 s); ``babbler_idle``: the babbler under SCHED_IDLE, so that it runs only when
    host and bench do not (a node with a CPU of its own, on a one-CPU guest)."""
    tmp.mkdir(parents=True)
    host_yaml = _host_profile(tmp, rate, link_timeout_ticks, flush_interval_s)
    pin = (lambda which: ["taskset", "-c", which]) if cpus and shutil.which("taskset") else \
        (lambda which: [])
    procs = []

    def start(argv, name, cpu):
        log = tmp / f"{name}.out"
        out = open(log, "wb")
        p = subprocess.Popen(pin(cpu) + argv, stdout=out, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, cwd=ROOT)
        procs.append((p, out))
        return log

    try:
        # the bench stands in for controllers with their own CPUs: give it real-time priority
        # (root only) so that other load on this machine does not starve it
        fifo = ["chrt", "-f", "70"] if rt and os.geteuid() == 0 and shutil.which("chrt") else []
        no_rt = [] if rt else ["--no-rt"]
        bench_log = start(fifo + _hil() + ["bench", "--bus", bus, "--rate", f"{rate:g}", "--mechanical",
                                           "--idle-exit", "60"] + no_rt,
                          "bench", cpus[0] if cpus else "")
        _wait_line(bench_log, "hil bench: on")
        sent_log = tmp / "babble-sent.txt"
        if babble_fps:
            idle = ["chrt", "-i", "0"] if babbler_idle and shutil.which("chrt") else []
            blog = start(idle + [sys.executable, "-m", "hil.lab.babble", "--bus", bus,
                          "--fps", f"{babble_fps:g}", "--seed", str(seed), "--log", str(sent_log),
                          "--consumed-share", f"{share:g}"],
                         "babble", cpus[0] if cpus else "")
            _wait_line(blog, "babble:")
            time.sleep(0.2)
        out = tmp / "run"
        host_argv = _hil() + ["run", "--bus", bus, "--host", str(host_yaml),
                              "--cycle", "maneuver_120s", "--duration", f"{seconds:g}",
                              "--out", str(out)] + no_rt
        if cpus:
            host_argv += ["--cpu", cpus[1]]
        steal0 = _steal_ms(cpus[1] if cpus else None)
        done = subprocess.run(host_argv, cwd=ROOT, capture_output=True, text=True,
                              timeout=host_timeout or seconds + 60)
        steal = _steal_ms(cpus[1] if cpus else None) - steal0
    finally:
        for p, f in reversed(procs):
            if p.poll() is None:
                p.send_signal(2)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            f.close()
    summary = json.loads((out / "summary.json").read_text())
    summary["host_exit"] = done.returncode
    summary["steal_ms"] = steal
    summary["host_stderr"] = done.stderr.strip().splitlines()[-1:] if done.stderr.strip() else []
    if babble_fps and sent_log.exists():
        summary["garbage_used"], summary["good"] = garbage_used(
            out / "frames.blf", read_sent(sent_log), run_drivers(out))
        summary["babble"] = (tmp / "babble.out").read_text().strip().splitlines()[-1]
    else:
        summary["garbage_used"], summary["good"] = 0, None
    return summary


def _steal_ms(cpu: str | None) -> float:
    """Time the hypervisor took from ``cpu`` (all CPUs: None) since boot, ms (/proc/stat's
    steal column, in USER_HZ ticks; 0 where there is none). A VM's vCPU stalls show there, and
    they are what misses deadlines here, flood or not."""
    try:
        lines = Path("/proc/stat").read_text().splitlines()
    except OSError:
        return 0.0
    name = "cpu" if cpu in (None, "") else f"cpu{cpu}"
    for line in lines:
        fields = line.split()
        if fields and fields[0] == name and len(fields) > 8:
            return int(fields[8]) * 1000 / os.sysconf("SC_CLK_TCK")
    return 0.0


def _link_timeout(host_yaml: Path) -> int:
    """The link timeout a host profile gives (the plausibility window of the answers)."""
    from hil.host.config import load_host_file
    return load_host_file(host_yaml).supervisor.link_timeout_ticks


def side_by_side(bus: str, rate: float, seconds: float, rounds: int, fps: float,
                 cpus: tuple[str, str] | None, share: float = 0.5,
                 link_timeout_ticks: int | None = None, rt: bool = True,
                 flush_interval_s: float | None = None, babbler_idle: bool = False) -> int:
    rows = []
    with tempfile.TemporaryDirectory(prefix="babble-") as tmp:
        for r in range(rounds):
            for flooded in (False, True):
                name = f"{'flood' if flooded else 'quiet'}{r}"
                s = one_run(Path(tmp) / name, bus, rate, seconds, fps if flooded else None,
                            seed=r + 1, cpus=cpus, share=share,
                            link_timeout_ticks=link_timeout_ticks, rt=rt,
                            flush_interval_s=flush_interval_s, babbler_idle=babbler_idle)
                rows.append((flooded, s))
                sch = s["scheduler"]
                print(f"  {name}: {s['ticks']} ticks, missed {sch['missed_deadlines']} in "
                      f"{sch.get('stalls', '?')} stalls, "
                      f"p99 {sch['lateness_us']['p99']:.0f} µs, ended {s['final_mode']} "
                      f"({s['reason']})", flush=True)
    timeout = link_timeout_ticks or _link_timeout(profiles_dir() / "host.yaml")
    print(f"\nbabble side by side: {bus}, host at {rate:g} Hz, {seconds:g} s per run, "
          f"flood {fps:.0f} frames/s, {100 * share:.0f} % of them on the consumed IDs, "
          f"link timeout {timeout} ticks{'' if link_timeout_ticks else ' (shipped)'}, "
          f"recording flushed every {flush_interval_s or 'shipped'} s"
          f"{', babbler under SCHED_IDLE' if babbler_idle else ''}\n")
    print("| run | ticks | missed deadlines | host CPU stolen ms | lateness p99 / p99.9 µs | drain "
          "limited | rejected frames (of them implausible echo / value) | garbage used | ended |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for flooded, s in rows:
        sch, c = s["scheduler"], s["counts"]
        rejected = sum(v for k, v in s["frame_counts"].items() if k != "GOOD")
        echo = s["frame_counts"].get("IMPLAUSIBLE_ECHO", 0)
        value = s["frame_counts"].get("IMPLAUSIBLE_VALUE", 0)
        print(f"| {'flood' if flooded else 'quiet'} | {s['ticks']} | {sch['missed_deadlines']} | "
              f"{s['steal_ms']:.0f} | "
              f"{sch['lateness_us']['p99']:.0f} / {sch['lateness_us']['p99.9']:.0f} | "
              f"{c.get('drain_limited', 0)} | {rejected:,} ({echo:,} / {value:,}) + "
              f"{c.get('filtered', 0):,} filtered | "
              f"{s['garbage_used'] if flooded else '–'} | {s['final_mode']}: {s['reason']} |")
        if flooded and s["good"] is not None and s["good"] != s["frame_counts"].get("GOOD", 0):
            print(f"  note: re-classified {s['good']:,} good frames, the host counted "
                  f"{s['frame_counts'].get('GOOD', 0):,}")
    quiet = sum(s["scheduler"]["missed_deadlines"] for f, s in rows if not f)
    loud = sum(s["scheduler"]["missed_deadlines"] for f, s in rows if f)
    used = sum(s["garbage_used"] for f, s in rows if f)
    tq = sum(s["ticks"] for f, s in rows if not f)
    tl = sum(s["ticks"] for f, s in rows if f)
    mq = statistics.median(s["scheduler"]["missed_deadlines"] for f, s in rows if not f)
    ml = statistics.median(s["scheduler"]["missed_deadlines"] for f, s in rows if f)
    print(f"\nmissed deadlines: quiet {quiet} in {tq:,} ticks ({1e3 * quiet / max(tq, 1):.2f} per 1000), "
          f"flooded {loud} in {tl:,} ticks ({1e3 * loud / max(tl, 1):.2f} per 1000); "
          f"median per run: quiet {mq:g}, flooded {ml:g}; host CPU stolen by the hypervisor: "
          f"quiet {sum(s['steal_ms'] for f, s in rows if not f):.0f} ms, flooded "
          f"{sum(s['steal_ms'] for f, s in rows if f):.0f} ms; garbage values used {used}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bus", default=None, help=f"bus spec (side by side default: {MULTICAST})")
    ap.add_argument("--fps", type=float, default=None,
                    help="frames per second (default: saturation of a 1 Mbit/s bus)")
    ap.add_argument("--seconds", type=float, default=None, help="how long (flood: until killed)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--log", type=Path, default=None, help="write the frames sent (flood)")
    ap.add_argument("--consumed-share", type=float, default=0.5,
                    help="share of the flood on the IDs the host consumes (0: other IDs only)")
    ap.add_argument("--side-by-side", action="store_true")
    ap.add_argument("--rate", type=float, default=1000.0, help="host tick rate, Hz (side by side)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--cpus", default="0,1", help="BENCH_AND_BABBLER,HOST CPUs ('' : no pinning)")
    ap.add_argument("--link-timeout-ticks", type=int, default=None,
                    help="side by side: the host's link timeout (default: profiles/host.yaml's); "
                         "loosen it where VM stalls delay the emulator's answers")
    ap.add_argument("--flush-interval-s", type=float, default=None,
                    help="side by side: the host's recording flush interval (default: the "
                         "profile's 0.5 s; a flush compresses the BLF buffer within one tick)")
    ap.add_argument("--no-rt", action="store_true",
                    help="side by side: bench and host without SCHED_FIFO (a one-CPU guest)")
    ap.add_argument("--babbler-idle", action="store_true",
                    help="side by side: the babbler under SCHED_IDLE (on a one-CPU guest, a "
                         "node with its own CPU: its frames load the bus, its CPU time not the "
                         "host's)")
    ap.add_argument("--residual", action="store_true",
                    help="lockstep: what the rules let through of CRC-valid garbage, without and "
                         "with the plausibility rules (--seconds, default 20; --per-tick; "
                         "--rate; --link-timeout-ticks)")
    ap.add_argument("--per-tick", type=int, default=20, help="residual: garbage frames a tick")
    args = ap.parse_args(argv)
    if args.residual:
        return residual(args.seconds or 20.0, args.per_tick, args.seed, args.rate,
                        args.link_timeout_ticks)
    fps = args.fps if args.fps is not None else saturation_fps()
    if args.side_by_side:
        cpus = tuple(args.cpus.split(",")) if args.cpus else None
        return side_by_side(args.bus or MULTICAST, args.rate, args.seconds or 10.0, args.rounds,
                            fps, cpus, args.consumed_share, args.link_timeout_ticks,
                            not args.no_rt, args.flush_interval_s, args.babbler_idle)
    if not args.bus:
        ap.error("--bus is required for the flood")
    return flood(args.bus, fps, args.seconds, args.seed, args.log, args.consumed_share)


if __name__ == "__main__":
    sys.exit(main())
