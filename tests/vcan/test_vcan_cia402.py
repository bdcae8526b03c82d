"""``hil bench`` and ``hil run`` as two processes on a real SocketCAN bus with the DC load as a
CiA 402 node (docs/design/cia402.md): bring-up by SDO and NMT, then a short cycle with a phase
fault on the drive, and the host's recording replays identical. ``candump`` is the witness of
what went on the wire; cantools decodes the drive's frames from the DBC, the CiA 402 frames are
named by their IDs in the DBC (SYNC, NMT) and in the node's EDS read by canopen (PDOs, SDO) and
read by the layouts of CiA 301/402 (typed here, not taken from the code).

As in test_vcan_hil.py: 200 Hz, no SCHED_FIFO, a link timeout of 100 ticks, and a heartbeat of
2 s (its consumer time 2.5 periods, 5 s), because the guest's one slow CPU stalls for tens
of ms at times. These are functional checks, not timing.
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
import cantools
import pytest
import yaml

from hil.cli import main as hil_main
from vcan_helpers import CAN_CHANNEL, Background, receivers, wait_until

pytestmark = [
    pytest.mark.vcan,
    pytest.mark.skipif(not shutil.which("candump"), reason="needs Debian's can-utils"),
]
pytest.importorskip("canopen")

ROOT = Path(__file__).resolve().parents[2]
BUS = f"socketcan:{CAN_CHANNEL}"
HIL = [sys.executable, "-m", "hil"]
RATE_HZ = 200
LINK_TIMEOUT_TICKS = 100
HEARTBEAT_MS = 2000
DBC = cantools.database.load_file(str(ROOT / "drivers" / "bench.dbc"))
HOST_CMD, DRIVE_FB, LOAD_FB = (DBC.get_message_by_name(n).frame_id
                               for n in ("HOST_CMD", "DRIVE_FB", "LOAD_FB"))
SYNC, NMT = (DBC.get_message_by_name(n).frame_id for n in ("SYNC", "NMT"))
NODE = 2                             # drivers/cia402_mapping.yaml


def node_cob_ids(node: int) -> tuple[int, ...]:
    """TPDO1, RPDO1 (0x1800/0x1400 sub1, 11 bits) of the EDS, SDO rx/tx as canopen's client
    speaks them, the heartbeat as CiA 301 gives it (function code 0b1110 << 7 | node ID)."""
    import canopen
    od = canopen.import_od(str(ROOT / "drivers" / "dc_load.eds"), node)
    sdo = canopen.RemoteNode(node, od).sdo
    return (od[0x1800][1].default & 0x7FF, od[0x1400][1].default & 0x7FF, 0b1110 << 7 | node,
            sdo.rx_cobid, sdo.tx_cobid)


TPDO1, RPDO1, HEARTBEAT, SDO_RX, SDO_TX = node_cob_ids(NODE)
OPERATION_ENABLED = (0x6F, 0x27)     # statusword mask, value (CiA 402 state coding)
CYCLE = {"description": "vcan CiA 402 test: 500 rpm in 3 s, hold",
         "points": [[0, 0], [1, 0], [4, 500], [8, 500]]}
SCENARIO = {"description": "phase 1 opens, then the drive reconfigures",
            "events": [{"t": 5.0, "open_phases": [1]}, {"t": 6.0, "reconfigure": True}]}
ENV = {"PYTHONDONTWRITEBYTECODE": ""}


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cia402")
    host = yaml.safe_load((ROOT / "profiles" / "host.yaml").read_text())
    host["rate_hz"] = RATE_HZ
    host["supervisor"]["link_timeout_ticks"] = LINK_TIMEOUT_TICKS
    mapping = yaml.safe_load((ROOT / "drivers" / "cia402_mapping.yaml").read_text())
    mapping["dbc"] = str(ROOT / "drivers" / "bench.dbc")
    mapping["load"]["cia402"] = {"eds": str(ROOT / "drivers" / "dc_load.eds"), "node": NODE,
                                 "heartbeat_ms": HEARTBEAT_MS}
    paths = {"host": d / "host.yaml", "cycle": d / "short.yaml", "scenario": d / "fault.yaml",
             "mapping": d / "mapping.yaml"}
    for key, data in (("host", host), ("cycle", CYCLE), ("scenario", SCENARIO),
                      ("mapping", mapping)):
        paths[key].write_text(yaml.safe_dump(data))
    return paths


@pytest.fixture(scope="module")
def run(tmp_path_factory, files):
    tmp = tmp_path_factory.mktemp("wire")
    out = tmp / "run"
    base = receivers()
    dump = Background(["stdbuf", "-oL", "candump", "-L", CAN_CHANNEL], tmp / "candump.log",
                      cwd=ROOT)
    wait_until(lambda: receivers() > base, 10, "candump listening")
    bench = Background(HIL + ["bench", "--bus", BUS, "--accept-bench-ctrl", "--rate",
                              str(RATE_HZ), "--host", str(files["host"]), "--mechanical",
                              "--watchdog-ms", "1000", "--mapping", str(files["mapping"])],
                       tmp / "bench.out", ENV, cwd=ROOT)
    try:
        bench.wait_output(r"^hil bench: on ", 120)
        host = subprocess.run(
            HIL + ["run", "--bus", BUS, "--cycle", str(files["cycle"]), "--scenario",
                   str(files["scenario"]), "--inject", "--host", str(files["host"]), "--out",
                   str(out), "--no-rt", "--mapping", str(files["mapping"])],
            capture_output=True, text=True, cwd=ROOT, env={**os.environ, **ENV}, timeout=180)
        time.sleep(0.3)
    finally:
        bench.stop(grace=15)
        dump.stop(grace=15)
    yield {"out": out, "host": host,
           "summary": json.loads((out / "summary.json").read_text()),
           "manifest": json.loads((out / "manifest.json").read_text()),
           "log": list(can.LogReader(str(out / "frames.blf"))),
           "wire": list(can.LogReader(str(tmp / "candump.log")))}


def test_the_cycle_with_a_phase_fault_completes_safe_over_canopen(run):
    host, summary = run["host"], run["summary"]
    assert host.returncode == 0, host.stdout + host.stderr
    assert summary["final_mode"] == "SAFE" and not summary["failed"], summary["reason"]
    assert "cycle complete" in summary["reason"]
    assert set(summary["frame_counts"]) == {"GOOD"}, summary["frame_counts"]
    # candump on the guest's one CPU drops frames of a busy bus now and then: it witnesses what
    # went on the wire; the counts come from the host's own recording
    ids = {m.arbitration_id for m in run["wire"]}
    assert {NMT, SDO_RX, SDO_TX, SYNC, RPDO1, TPDO1, HEARTBEAT} <= ids
    assert LOAD_FB not in ids                  # the load speaks CANopen only
    # one RPDO1 and one SYNC per HOST_CMD (the final disabled command included), the SYNC's
    # counter 1..240 in turn
    sent = [m for m in run["log"] if not m.is_rx]
    cmds = [m for m in sent if m.arbitration_id == HOST_CMD]
    syncs = [m.data[0] for m in sent if m.arbitration_id == SYNC]
    assert len(syncs) == len(cmds) == summary["ticks"] + 1
    assert len([m for m in sent if m.arbitration_id == RPDO1]) == len(cmds)
    assert syncs == [k % 240 + 1 for k in range(len(syncs))]
    # the load ran: TPDO1 reported operation enabled, its torque actual non-zero
    tpdos = [m for m in run["log"] if m.is_rx and m.arbitration_id == TPDO1]
    enabled = [m for m in tpdos
               if int.from_bytes(m.data[0:2], "little") & OPERATION_ENABLED[0] == OPERATION_ENABLED[1]]
    assert enabled and any(int.from_bytes(m.data[6:8], "little", signed=True) for m in enabled)
    # the drive's phase fault reached DRIVE_FB, then its fault-tolerant references
    drive = [DBC.decode_message(DRIVE_FB, bytes(m.data), decode_choices=False) for m in run["log"]
             if m.is_rx and m.arbitration_id == DRIVE_FB]
    masks = [d["OpenPhaseMask"] for d in drive]
    assert masks[0] == 0 and 1 in masks
    assert 1 in [d["FtcActive"] for d in drive[masks.index(1):]]
    # the bring-up is in the manifest: SDO writes and NMT start
    record = run["manifest"]["cia402"]
    assert record["nmt"] == ["pre-operational", "start"]
    assert ["0x1005", SYNC] == record["sdo_writes"][1][:2]


def test_the_host_recording_replays_identical(run, capsys):
    status = hil_main(["replay", "check", str(run["out"] / "frames.blf")])
    printed = capsys.readouterr().out
    assert status == 0 and "identical:" in printed, printed
