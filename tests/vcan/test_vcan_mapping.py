"""``hil bench --mapping`` and ``hil run --mapping`` as two processes on a real SocketCAN bus:
the example second bench of tests/drivers/data (its command over two frames, other IDs and
scales, no tick, no echo, no receipt) runs a short cycle to SAFE, every frame on the wire one
of its DBC's (read with cantools, not the project's codec), and the run replays identically.

Rates and timeouts as tests/vcan/test_vcan_hil.py says for this one-CPU guest: 200 Hz, the host
without SCHED_FIFO, 100 ticks before a controller counts as lost. Functional, not timing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import can
import cantools
import pytest
import yaml

from hil.cli import main as hil_main
from vcan_helpers import CAN_CHANNEL, Background

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
BUS = f"socketcan:{CAN_CHANNEL}"
HIL = [sys.executable, "-m", "hil"]
MAPPING = ROOT / "tests" / "drivers" / "data" / "other_bench_mapping.yaml"
DBC = cantools.database.load_file(str(MAPPING.parent / "other_bench.dbc"))
RATE_HZ = 200
CYCLE = {"description": "vcan mapping test: 300 rpm in 2 s, hold", "points": [[0, 0], [1, 0], [3, 300], [5, 300]]}
ENV = {"PYTHONDONTWRITEBYTECODE": ""}


def test_bench_and_run_speak_the_second_mapping_on_vcan(tmp_path):
    host = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    host["rate_hz"] = RATE_HZ
    host["supervisor"]["link_timeout_ticks"] = 100
    (tmp_path / "host.yaml").write_text(yaml.safe_dump(host))
    (tmp_path / "cycle.yaml").write_text(yaml.safe_dump(CYCLE))
    bench = Background(HIL + ["bench", "--bus", BUS, "--rate", str(RATE_HZ), "--host",
                              str(tmp_path / "host.yaml"), "--mechanical", "--watchdog-ms",
                              "1000", "--mapping", str(MAPPING)], tmp_path / "bench.out", ENV,
                       cwd=ROOT)
    try:
        bench.wait_output(r"^hil bench: on ", 120)
        out = tmp_path / "run"
        run = subprocess.run(HIL + ["run", "--bus", BUS, "--cycle", str(tmp_path / "cycle.yaml"),
                                    "--host", str(tmp_path / "host.yaml"), "--mapping",
                                    str(MAPPING), "--out", str(out), "--no-rt"],
                             capture_output=True, text=True, timeout=300, cwd=ROOT,
                             env={**os.environ, **ENV})
    finally:
        bench.stop(grace=15)
    assert run.returncode == 0, run.stdout + run.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["final_mode"] == "SAFE" and not summary["failed"]
    assert set(summary["frame_counts"]) == {"GOOD"}, summary["frame_counts"]
    names = {}
    for msg in can.LogReader(str(out / "frames.blf")):
        m = DBC.get_message_by_frame_id(msg.arbitration_id)   # KeyError: not of this DBC
        names.setdefault(m.name, []).append(m.decode(msg.data, decode_choices=False))
    assert set(names) == {"INV_CMD", "DCL_CMD", "INV_STATUS", "DCL_STATUS"}
    assert len(names["INV_CMD"]) == len(names["DCL_CMD"]) == summary["ticks"] + 1
    top = max(s["Speed"] for s in names["INV_STATUS"])             # 1/min
    assert 300 - 5 <= top <= 300 + 5                              # the hold, within its ripple
    # the manifest carries the mapping: replay needs no --mapping
    assert hil_main(["replay", "check", str(out / "frames.blf")]) == 0
