"""``hil demo``: the emulator and the real-time host on one bus, the maneuver with a phase
fault and its reconfiguration, compared with the full-scale reference.

The bus is socketcan:vcan0 when one is up (the emulator then runs as its own ``hil bench``
process), otherwise python-can's in-process virtual bus with the emulator answering in the
host's own thread after each tick.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path

from enps_drivers.bus import bus_settings, describe, open_bus
from enps_drivers.host import HostDrivers
from hil.bench.emulator import Emulator
from hil.bench.process import poll
from hil.compare import compare, reference_run
from hil.errors import BusError
from hil.figures import overlay_figure, time_figures
from hil.report import write_report
from hil.results import read_csv, write_json
from hil.session.realtime import host_receive_ids, run_host
from hil.session.config import Session

VCAN = "vcan0"


def vcan_up(channel: str = VCAN) -> bool:
    """A SocketCAN interface ``channel`` exists and this kernel can open CAN sockets."""
    if not os.path.exists(f"/sys/class/net/{channel}"):
        return False
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (OSError, AttributeError):
        return False
    return True


@contextmanager
def emulator_on(session: Session, bus: dict):
    """Run the bench emulator on ``bus`` (enps_drivers.bus.bus_settings) for the duration of the
    block; yields the in-process peer to call after each host tick (virtual bus), or None (its
    own ``hil bench`` process on any other bus)."""
    spec = describe(bus)
    if bus["interface"] != "virtual":
        from hil.cli import bus_argv
        cmd = [sys.executable, "-m", "hil", "bench", *bus_argv(bus), "--accept-bench-ctrl",
               "--rate", f"{1 / session.settings.dt:g}", "--idle-exit", "10",
               "--mapping", session.sources["mapping"]["path"]]   # the protocol the host speaks
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        ready = proc.stdout.readline()
        if proc.poll() is not None or "hil bench: on" not in ready:
            raise BusError(f"the emulator did not start on {spec}: {ready.strip() or proc.stdout.read().strip()}")
        try:
            yield None
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        return
    # One process: the emulator answers in the host's thread right after each tick's sends
    # (two threads would share the GIL and a spinning host would starve the emulator).
    emulator = Emulator(session.bench, session.settings.dt, accept_bench_ctrl=True,
                        mapping=session.settings.mapping)
    with open_bus(bus) as handle:
        yield lambda n: poll(emulator, handle, n)


def _console(args, out: Path, bus: dict):
    """The operator console's link (and its server with --console); none without args."""
    if args is None:
        return nullcontext()
    from hil.console.launch import console_from_args
    return console_from_args(args, out, bus, inject=True)


def run_demo(session: Session, out: Path, realtime: bool = True,
             console_args=None, bus: dict | None = None) -> tuple[int, dict]:
    """The demo on ``bus`` (enps_drivers.bus.bus_settings; None: vcan0 when up, else a virtual bus)."""
    chosen = bus is None
    if chosen:
        bus = bus_settings(f"socketcan:{VCAN}" if vcan_up() else "virtual:hil-demo")
    spec = describe(bus)
    print(f"hil demo: bus {spec}" + ("" if bus["interface"] != "virtual" or not chosen else
          f" (no {VCAN} here: python-can's in-process virtual bus, the emulator answering in "
          "the host's process)"), flush=True)
    t0 = time.perf_counter()
    with emulator_on(session, bus) as peer:
        with open_bus(bus, receive_ids=host_receive_ids(HostDrivers(session.settings.mapping))) as handle, \
                _console(console_args, out, bus) as console:
            result, summary = run_host(session, handle, out, bus_spec=spec, bitrate=bus.get("bitrate"), inject=True,
                                       realtime=realtime, peer=peer, command="demo",
                                       console=console)
    cols = read_csv(out / "signals.csv")
    running = {k: v[cols["mode"] == 2] for k, v in cols.items()}
    ref = reference_run(session.plant, session.cycle, session.settings, session.bench,
                        duration=result.host.duration)
    summary["comparison"] = compare(ref.as_dict(), running, session.plant.propulsion.rated_speed_rpm,
                                    t_end=result.host.duration)
    summary["wall_time_s"] = time.perf_counter() - t0
    write_json(out / "summary.json", summary)
    t_end = result.host.duration
    events = [(t, label) for t, label in session.scenario.markers() if t <= t_end]
    time_figures(running, out, torque_base=session.plant.rated_torque, title="demo", events=events)
    overlay_figure(ref.as_dict(), running, out / "overlay_reference.png", session.plant.rated_torque,
                   events=events, title=f"demo on {spec}: {session.cycle.name} "
                                        f"({session.scenario.name}) against the reference")
    c = summary["comparison"]
    print(f"hil demo: shaft vs full-scale reference: max {c['speed_max_diff_pct_rated']:.3f} %, "
          f"rms {c['speed_rms_diff_pct_rated']:.3f} % of rated speed")
    print(f"hil demo: report {write_report(out)}")
    return (1 if result.host.failed else 0), summary
