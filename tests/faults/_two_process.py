"""Run inside tools/netns (a loopback-only network namespace): ``hil bench`` and ``hil run`` as
two processes on udp_multicast; the host is killed with SIGKILL mid-run. Prints one JSON line:
what the bench says it did after the host vanished, and where the host's run directory is.

    tools/netns run -- .venv/bin/python tests/faults/_two_process.py OUT_DIR

Both ends get the timeouts this test needs on a busy machine, not the shipped ones: with both
cores busy, datagrams on loopback reach the other process up to 10 ticks late (measured here),
which the shipped 3-tick link timeout takes for a lost drive before the host is ever killed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import can

from enps_drivers.dbc import load_protocol
from hil.lab.twoproc import host_profile_copy

HOST_CMD = load_protocol().frame("HOST_CMD").frame_id

ROOT = Path(__file__).resolve().parents[2]
BUS = "udp_multicast:239.74.163.2"
HIL = [sys.executable, "-m", "hil"]
LINK_TIMEOUT_TICKS = 50      # the host's (as tests/twoproc): 1 kHz ticks
WATCHDOG_MS = 200            # the bench's command watchdog
START_S = 240                # a process's start took 44 s here with both cores busy
# the watchdog is checked once per bench loop (1 ms): a trip this much later than its timeout
# means the bench was not scheduled (94 ms once here, other work's SCHED_FIFO processes on both
# cores): the pair measured the machine and is tried again
TRIP_LATE_TICKS = 10


def wait_for(predicate, timeout: float, what: str):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise SystemExit(f"timed out waiting for {what}")


def attempt(out: Path) -> dict | str:
    """One bench + host pair; the host SIGKILLed mid-run. A string: the host ended by itself."""
    out.mkdir(parents=True, exist_ok=True)
    fifo = ["chrt", "-f", "70"] if os.geteuid() == 0 and shutil.which("chrt") else []
    bench_out = out / "bench.out"
    with open(bench_out, "wb") as f:
        bench = subprocess.Popen(fifo + HIL + ["bench", "--bus", BUS, "--mechanical",
                                               "--watchdog-ms", str(WATCHDOG_MS), "--idle-exit", str(START_S)],
                                 stdout=f, stderr=subprocess.STDOUT, cwd=ROOT)
    run_dir = out / "run"
    try:
        wait_for(lambda: "hil bench: on" in bench_out.read_text(), START_S, "the bench")
        host_yaml = host_profile_copy(out, None, LINK_TIMEOUT_TICKS)
        host = subprocess.Popen(HIL + ["run", "--bus", BUS, "--duration", "60", "--host", str(host_yaml),
                                       "--out", str(run_dir)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        timing = run_dir / "timing.csv"
        # well into the run: 1.6 s of ticks flushed (RUN starts ~0.05 s in)
        wait_for(lambda: host.poll() is not None or
                 (timing.exists() and timing.read_text().count("\n") > 1600), START_S,
                 "the host's ticks")
        if host.poll() is not None:
            summary = json.loads((run_dir / "summary.json").read_text())
            return f"{summary['final_mode']}: {summary['reason']}"
        time.sleep(0.237)   # somewhere between two flushes
        host.send_signal(signal.SIGKILL)
        host.wait()
        time.sleep(1.0)
    finally:
        bench.send_signal(signal.SIGINT)
        bench.wait(20)
    text = bench_out.read_text()
    answered = int(re.search(r"([\d,]+) commands answered", text).group(1).replace(",", ""))
    watchdog = int(re.search(r"watchdog (\d+)", text).group(1))
    trip = re.search(r"no HOST_CMD for (\d+) ticks: torque off, gates disabled", text)
    frames = list(can.LogReader(str(run_dir / "frames.blf")))   # readable after a kill -9
    cmds = sum(1 for m in frames if m.arbitration_id == HOST_CMD and not m.is_rx)
    return {"bench_answered": answered, "watchdog_trips": watchdog,
            "watchdog_after_ticks": int(trip.group(1)) if trip else None,
            "logged_commands": cmds, "logged_frames": len(frames), "bench_output": text,
            "run_dir": str(run_dir), "watchdog_ms": WATCHDOG_MS}


def main(out: Path) -> int:
    # a loaded machine can make the host lose the bench by itself before it is killed (udp on
    # loopback has no real-time guarantee), or hold the bench off its watchdog check: then try
    # again with a fresh pair, and say so
    starved = []
    for i in range(3):
        r = attempt(out / f"attempt{i}")
        if isinstance(r, dict) and (r["watchdog_after_ticks"] or 0) > WATCHDOG_MS + TRIP_LATE_TICKS:
            r = f"bench starved: watchdog tripped {r['watchdog_after_ticks']} ticks after the last command"
        if isinstance(r, dict):
            r["starved"], r["trip_late_ticks"] = starved, TRIP_LATE_TICKS
            print(json.dumps(r))
            return 0
        starved.append(r)
    raise SystemExit(f"the machine starved all 3 pairs: {starved}")


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
