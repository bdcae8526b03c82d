"""A recording of the bus by a logger no one here wrote (``candump -L``) replays: ``hil replay
check`` recomputes every host frame from it, bit for bit, in a run whose answers come late.

Two processes on vcan0, ``hil bench`` and ``hil run`` at 200 Hz. The emulator holds every
answer back by 9 of its own ticks (the DELAY comm fault of its scenario, drivers/faults.py),
and its clock runs at 10× the host's rate (``--rate 2000``: its model then steps 0.5 ms per
command, a slow bench, which the replay does not mind), so the held answers go out at 0.5 ms
steps 4.5-5 ms after their command: some before the host's next drain, some after its next
command, some in between — recorded before the command although the host drained them a tick
later. The bus order alone cannot place those; the host's receipts (HOST_RECEIPT) can. The test
first makes sure the run has them (ticks where the frames candump has between two commands are
not what the host drained, by the host's own log), so that it cannot pass without them.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest
import yaml

from enps_drivers.dbc import load_protocol
from hil.cli import main as hil_main
from vcan_helpers import CAN_CHANNEL, Background, receivers, wait_until

pytestmark = [
    pytest.mark.vcan,
    pytest.mark.skipif(not shutil.which("candump"), reason="needs Debian's can-utils "
                       "(apt-get install can-utils; `tools/vcan prepare` does it as root)"),
]

ROOT = Path(__file__).resolve().parents[2]
BUS = f"socketcan:{CAN_CHANNEL}"
HIL = [sys.executable, "-m", "hil"]
RATE_HZ, BENCH_RATE_HZ, DELAY_BENCH_TICKS = 200, 2000, 9
HOST_CMD = load_protocol().frame("HOST_CMD").frame_id
FEEDBACK = {load_protocol().frame(n).frame_id for n in ("DRIVE_FB", "DRIVE_FB2", "LOAD_FB")}
CYCLE = {"description": "vcan recorder test: 300 rpm in 2 s, hold",
         "points": [[0, 0], [1, 0], [3, 300], [5, 300]]}
DELAY = {"description": "every answer held 9 emulator ticks",
         "events": [{"t": 0.0, "comm": "delay", "target": "both", "value": DELAY_BENCH_TICKS,
                     "duration": 0}]}
ENV = {"PYTHONDONTWRITEBYTECODE": ""}       # keep compiled bytecode: the guest starts slowly


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """The run directory of a two-process run and candump's log of it (candump.log beside)."""
    d = tmp_path_factory.mktemp("recorder")
    host = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    host["rate_hz"] = RATE_HZ
    host["supervisor"]["link_timeout_ticks"] = 20   # answers 1-2 ticks late are still fresh
    for name, data in (("host", host), ("cycle", CYCLE), ("delay", DELAY)):
        (d / f"{name}.yaml").write_text(yaml.safe_dump(data))
    base = receivers()
    # a large socket buffer: a logger that drops frames makes the trace undecidable (exit 4)
    dump = Background(["stdbuf", "-oL", "candump", "-L", "-r", "4194304", CAN_CHANNEL],
                      d / "candump.log", cwd=ROOT)
    bench = None
    try:
        wait_until(lambda: receivers() > base, 10, "candump listening")
        bench = Background(HIL + ["bench", "--bus", BUS, "--rate", str(BENCH_RATE_HZ),
                                  "--host", str(d / "host.yaml"), "--mechanical",
                                  "--watchdog-ms", "1000", "--scenario", str(d / "delay.yaml")],
                           d / "bench.out", ENV, cwd=ROOT)
        bench.wait_output(r"^hil bench: on ", 120)
        run = subprocess.run(HIL + ["run", "--bus", BUS, "--cycle", str(d / "cycle.yaml"),
                                    "--host", str(d / "host.yaml"), "--out", str(d / "run"),
                                    "--no-rt"], capture_output=True, text=True, cwd=ROOT,
                             env={**os.environ, **ENV}, timeout=300)
        assert run.returncode == 0, run.stdout + run.stderr
        time.sleep(0.3)          # the emulator's last answers reach candump
    finally:
        if bench is not None:
            bench.stop(grace=15)
        dump.stop(grace=15)
    shutil.copy(d / "candump.log", d / "run" / "candump.log")
    return d / "run"


def drains(frames, rx) -> list[list[bytes]]:
    """Per tick k, the feedback frames between command k-1 and command k; ``rx`` says which
    frames are received ones (the host's log marks them, a recorder's has no direction)."""
    out = [[]]
    for m in frames:
        if m.arbitration_id == HOST_CMD and not m.is_extended_id and not rx(m):
            out.append([])
        elif rx(m) and m.arbitration_id in FEEDBACK and not m.is_extended_id:
            out[-1].append(bytes(m.data))
    return out[1:]


def test_candump_recording_of_a_run_with_late_answers_checks_identical(recorded, capsys):
    log = list(can.LogReader(str(recorded / "frames.blf")))
    wire = list(can.LogReader(str(recorded / "candump.log")))
    host_drains = drains(log, lambda m: m.is_rx)
    bus_drains = drains(wire, lambda m: m.arbitration_id != HOST_CMD)
    # candump saw every command the host sent, in order, byte for byte
    sent = [bytes(m.data) for m in log if not m.is_rx and m.arbitration_id == HOST_CMD]
    assert [bytes(m.data) for m in wire if m.arbitration_id == HOST_CMD] == sent
    # the run has what the test is about: ticks where what candump holds between two commands
    # is not what the host drained (an answer recorded before the command after the host's drain)
    apart = [k for k, (a, b) in enumerate(zip(host_drains, bus_drains)) if a != b]
    assert len(apart) >= 5, f"only {len(apart)} ticks with answers between drain and command"
    summary = json.loads((recorded / "summary.json").read_text())
    assert summary["final_mode"] == "SAFE" and not summary["failed"]

    assert hil_main(["replay", "check", str(recorded / "frames.blf")]) == 0
    own = capsys.readouterr().out
    status = hil_main(["replay", "check", str(recorded / "candump.log"), "--manifest",
                       str(recorded / "manifest.json")])
    printed = capsys.readouterr().out
    assert status == 0 and "identical:" in printed, printed
    # every host frame (commands and receipts) compared, and late answers among the inputs
    assert f"identical: {2 * len(sent):,} frames over {len(sent):,} ticks" in printed, printed
    assert "answers drained late" in printed and "answers drained late" in own, printed
    assert "drains from" in printed and "host receipts" in printed
