"""The real-time host (hil.host.runtime) and the emulator serving its CiA 402 node in a thread,
on one python-can ``virtual`` bus: bring-up over the bus, then the short cycle to SAFE. An
in-process peer thread on a loaded machine answers up to ~20 ticks late, so the host profile
copy allows 50 ticks before a controller is lost (as tests/bringup do), at 200 Hz (the
emulator thread shares the interpreter with the host's)."""

from __future__ import annotations

import threading
import time

import can
import pytest
import yaml

from enps_drivers.cia402_bringup import bring_up_on_bus
from hil.bench.cia402_node import Cia402Emulator
from hil.bench.process import serve
from hil.host.runtime import HostRuntime
from hil.host.supervisor import Mode
from hil.host.tick import HostTick
from hil.profiles import resolve
from hil.session.config import open_session

pytestmark = pytest.mark.slow


def test_a_run_on_a_bus_brings_the_node_up_and_ends_safe(mapping, short_cycle, tmp_path):
    host_file = tmp_path / "host.yaml"
    profile = yaml.safe_load(resolve("host", "").read_text())
    profile["supervisor"]["link_timeout_ticks"] = 50
    profile["rate_hz"] = 200
    host_file.write_text(yaml.safe_dump(profile))
    s = open_session(host=str(host_file), cycle=str(short_cycle), mechanical=True,
                     mapping=mapping.path)
    dt = s.settings.dt
    channel = 4020 + id(tmp_path) % 1000    # a number: the BLF writer keeps it
    node_bus = can.Bus(interface="virtual", channel=channel)
    host_bus = can.Bus(interface="virtual", channel=channel)
    emu = Cia402Emulator(s.bench, dt, mapping.cia402)
    stop = threading.Event()
    t = threading.Thread(target=serve, args=(emu, node_bus, dt),
                         kwargs={"stop_event": stop, "watchdog_ticks": 500}, daemon=True)
    t.start()
    try:
        record = bring_up_on_bus(host_bus, mapping.cia402, dt)
        assert record["heartbeat"] == "OPERATIONAL"
        host = HostTick(s.settings, s.plant, s.cycle, s.scenario)
        (tmp_path / "run").mkdir()
        result = HostRuntime(host, host_bus, tmp_path / "run", realtime=False).run()
        # the node's thread may still be taking the last SYNCs off its queue (a busy machine)
        deadline = time.monotonic() + 5.0
        while emu.cia402.syncs < result.counts.ticks - 1 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        t.join(5)
        node_bus.shutdown()
        host_bus.shutdown()
    assert host.mode is Mode.SAFE, host.reason
    assert "cycle complete" in host.reason and not host.failed, host.reason
    assert emu.cia402.syncs >= result.counts.ticks - 1 and emu.cia402.sync_gaps == 0, emu.cia402.log
