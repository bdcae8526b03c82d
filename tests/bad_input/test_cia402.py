"""Bad input for the CiA 402 load: a bad cia402 section of a mapping, and a node that does not
answer its bring-up: one line, exit 2, nothing sent to a bench but the bring-up's requests."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

pytest.importorskip("canopen")

ROOT = Path(__file__).resolve().parents[2]


def mapping(tmp_path, cia402) -> Path:
    data = yaml.safe_load((ROOT / "drivers" / "cia402_mapping.yaml").read_text())
    data["dbc"] = str(ROOT / "drivers" / "bench.dbc")
    data["load"] = {"cia402": cia402}
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_a_node_id_out_of_range(fails, tmp_path):
    m = mapping(tmp_path, {"eds": str(ROOT / "drivers" / "dc_load.eds"), "node": 200})
    fails(["sil", "--mapping", str(m), "--out", str(tmp_path / "o")], "bad.yaml",
          "load.cia402.node", "1..127")


def test_a_node_whose_cob_ids_are_bench_frames(fails, tmp_path):
    m = mapping(tmp_path, {"eds": str(ROOT / "drivers" / "dc_load.eds"), "node": 1})
    fails(["sil", "--mapping", str(m), "--out", str(tmp_path / "o")], "bad.yaml",
          "load.cia402.node", "node 1's EMCY", "HOST_RECEIPT")


def test_an_eds_that_is_not_there(fails, tmp_path):
    m = mapping(tmp_path, {"eds": "gone.eds", "node": 2})
    fails(["sil", "--mapping", str(m), "--out", str(tmp_path / "o")], "load.cia402.eds",
          "no such file")


def test_a_node_that_does_not_answer_its_bring_up(fails, tmp_path):
    fails(["run", "--bus", "virtual:cia402-nobody", "--mapping",
           str(ROOT / "drivers" / "cia402_mapping.yaml"), "--no-rt", "--busload-limit", "0.8",
           "--out", str(tmp_path / "o")],
          "CANopen node 2", "0x1000", "No SDO response")


def test_the_cia402_schedule_at_1_khz_is_above_the_bus_load_limit(fails, tmp_path):
    """RPDO1 (4 bytes), SYNC (1) and TPDO1 (8) every tick on top of HOST_CMD, HOST_RECEIPT and
    DRIVE_FB (8 each) and DRIVE_FB2 every 10th: 95 + 65 + 4·135 + 13.5 bits by Davis et al.'s
    worst case, plus the heartbeats (65 bits every 100 and every 25 ticks), 716.8 bits a tick:
    71.7 % of 1 Mbit/s at 1 kHz, above the 70 % limit."""
    fails(["run", "--bus", "virtual:cia402-nobody", "--mapping",
           str(ROOT / "drivers" / "cia402_mapping.yaml"), "--no-rt", "--out", str(tmp_path / "o")],
          "1000 Hz", "71.7 %", "70 % limit")
