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


def test_an_eds_that_is_not_there(fails, tmp_path):
    m = mapping(tmp_path, {"eds": "gone.eds", "node": 2})
    fails(["sil", "--mapping", str(m), "--out", str(tmp_path / "o")], "load.cia402.eds",
          "no such file")


def test_a_node_that_does_not_answer_its_bring_up(fails, tmp_path):
    fails(["run", "--bus", "virtual:cia402-nobody", "--mapping",
           str(ROOT / "drivers" / "cia402_mapping.yaml"), "--no-rt", "--out", str(tmp_path / "o")],
          "CANopen node 2", "0x1000", "No SDO response")
