"""hil bench's command watchdog: on by default, off only when asked (--disable-watchdog)."""

import threading

import pytest

from enps_drivers.bus import open_bus
from enps_drivers.host import HostDrivers
from hil.bench.emulator import Emulator
from hil.bench.process import serve
from hil.bench.profile import load_bench
from hil.cli import main

DT = 1e-3


def _serve_after_one_command(watchdog_ticks, channel):
    """One enabled HOST_CMD, then silence for 0.3 s: what the emulator did meanwhile."""
    bench = load_bench()
    emulator = Emulator(bench, DT)
    stop = threading.Event()
    with open_bus(f"virtual:{channel}") as bench_bus, open_bus(f"virtual:{channel}") as host_bus:
        host_bus.send(HostDrivers().command(0, 0.0, 0.0, True, True, False))
        timer = threading.Timer(0.3, stop.set)
        timer.start()
        serve(emulator, bench_bus, DT, watchdog_ticks=watchdog_ticks, stop_event=stop)
        timer.cancel()
    return emulator.counts


def test_the_watchdog_trips_when_the_commands_stop():
    # 20 ticks of 1 ms: 0.3 s of silence is 15 times that
    assert _serve_after_one_command(20, "wd-on").watchdog_trips == 1


def test_no_watchdog_keeps_the_last_command():
    counts = _serve_after_one_command(None, "wd-off")
    assert counts.commands == 1 and counts.watchdog_trips == 0


def test_disable_watchdog_is_said_out_loud(capsys):
    assert main(["bench", "--bus", "virtual:wd-cli", "--no-rt", "--idle-exit", "0.1",
                 "--disable-watchdog"]) == 0
    captured = capsys.readouterr()
    assert "WARNING: watchdog disabled" in captured.err
    assert "watchdog disabled" in captured.out     # and the closing line says so too


@pytest.mark.parametrize("ms", ["1e12", "1001"])
def test_a_large_watchdog_is_refused_not_switched_off(ms, capsys):
    assert main(["bench", "--bus", "virtual:wd-cli", "--no-rt", "--watchdog-ms", ms]) == 2
    assert "expected <= 1000 ms" in capsys.readouterr().err
