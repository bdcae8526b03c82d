"""python-can's bus options on a real SocketCAN bus, with can-utils as the witnesses:
``hil send -i socketcan -c vcan0`` puts on the wire what candump sees, and ``hil monitor``, its
bus named by python-can's CAN_* environment only, records with ``-l`` the lines candump -L
prints for the same frames."""

from __future__ import annotations

import shutil
import subprocess
import threading

import can
import cantools
import pytest

from enps_drivers.dbc import BENCH_DBC
from hil.cli import main

pytestmark = [
    pytest.mark.vcan,
    pytest.mark.skipif(not shutil.which("candump"), reason="needs Debian's can-utils"),
]
TIMEOUT = 10.0


def _lines(path) -> list[str]:
    """``ID#DATA`` of each line of a candump log (timestamps, channel and R/T left out)."""
    return [line.split()[2] for line in path.read_text().splitlines() if line.strip()]


def test_hil_send_with_python_can_options_reaches_candump(vcan_bus, spawn, wait_receivers,
                                                           can_channel, tmp_path):
    dump = spawn(["stdbuf", "-oL", "candump", "-L", can_channel])
    wait_receivers(2)
    assert main(["send", "-i", "socketcan", "-c", can_channel, "HOST_CMD", "Tick=77"]) == 0
    dump.wait_output(r"^\(.*\) \S+ 080#", TIMEOUT)
    dump.stop()
    log = tmp_path / "dump.log"
    shutil.copy(dump.log, log)
    (msg,) = list(can.LogReader(log))
    db = cantools.database.load_file(str(BENCH_DBC))
    assert db.decode_message(msg.arbitration_id, bytes(msg.data))["Tick"] == 77


def test_monitor_records_what_candump_prints(vcan_bus, spawn, wait_receivers, can_channel,
                                            tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("CAN_INTERFACE", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL", can_channel)
    monkeypatch.chdir(tmp_path)
    dump = spawn(["stdbuf", "-oL", "candump", "-L", can_channel])
    codes = []
    monitor = threading.Thread(target=lambda: codes.append(main(["monitor", "--duration", "6", "-l"])))
    monitor.start()
    wait_receivers(3)                  # vcan_bus, candump and the monitor
    for text in ("080#0102030405060708", "181#DEADBEEF", "7D0#", "123#11"):
        subprocess.run(["cansend", can_channel, text], check=True, timeout=TIMEOUT)
    dump.wait_output(r"^\(.*\) \S+ 123#11", TIMEOUT)
    monitor.join()
    dump.stop()
    (log,) = tmp_path.glob("candump-*.log")      # candump -l's name
    witness = tmp_path / "witness.log"
    shutil.copy(dump.log, witness)
    assert codes == [0]
    assert _lines(log) == _lines(witness) == ["080#0102030405060708", "181#DEADBEEF", "7D0#", "123#11"]
    assert all(line.split()[1] == can_channel for line in log.read_text().splitlines())
