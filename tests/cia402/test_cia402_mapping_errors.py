"""A mapping's ``load: cia402:`` section: each mistake one ConfigError naming the file and key."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from enps_drivers.mapping import load_mapping
from hil.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def mapping_with(tmp_path: Path, load) -> Path:
    data = yaml.safe_load((ROOT / "drivers" / "cia402_mapping.yaml").read_text())
    data["dbc"] = str(ROOT / "drivers" / "bench.dbc")
    data["load"] = load
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("load, key, words", [
    ({"cia402": {"eds": "x.eds", "node": 0}}, "load.cia402.node", "1..127"),
    ({"cia402": {"eds": "x.eds", "node": 128}}, "load.cia402.node", "1..127"),
    ({"cia402": {"node": 2}}, "load.cia402.eds", "missing"),
    ({"cia402": {"eds": "nowhere.eds", "node": 2}}, "load.cia402.eds", "no such file"),
    ({"cia402": {"eds": "ROOT", "node": 2, "rate": 1}}, "load.cia402.rate", "unknown key"),
    ({"cia402": {"eds": "ROOT", "node": 2, "heartbeat_ms": 0}}, "load.cia402.heartbeat_ms", "1..65535"),
    ({"cia402": {"eds": "ROOT", "node": 2}, "torque": "LOAD_FB.LoadTorque"}, "load", "cia402 alone"),
    ({"cia402": [2]}, "load.cia402", "expected {eds"),
    # node 1's CiA 301 default EMCY is the bench DBC's HOST_RECEIPT
    ({"cia402": {"eds": "ROOT", "node": 1}}, "load.cia402.node", "node 1's EMCY"),
])
def test_a_bad_cia402_section_is_named(tmp_path, load, key, words):
    eds = str(ROOT / "drivers" / "dc_load.eds")
    if isinstance(load.get("cia402"), dict) and load["cia402"].get("eds") == "ROOT":
        load["cia402"]["eds"] = eds
    with pytest.raises(ConfigError) as err:
        load_mapping(mapping_with(tmp_path, load))
    text = str(err.value)
    assert "\n" not in text and key in text and words in text and "m.yaml" in text, text


def test_an_eds_that_is_no_cia402_cst_node_is_named(tmp_path):
    eds = tmp_path / "other.eds"
    text = (ROOT / "drivers" / "dc_load.eds").read_text()
    eds.write_text(text.replace("[6071]", "[5071]").replace("0x6071", "0x5071"))
    with pytest.raises(ConfigError) as err:
        load_mapping(mapping_with(tmp_path, {"cia402": {"eds": str(eds), "node": 2}}))
    assert "other.eds" in str(err.value) and "CiA 402" in str(err.value), str(err.value)


def test_a_cob_id_on_a_bench_frame_names_the_frame(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_mapping(mapping_with(tmp_path, {"cia402": {"eds": str(ROOT / "drivers" / "dc_load.eds"),
                                                        "node": 1}}))
    assert "HOST_RECEIPT of bench.dbc" in str(err.value), str(err.value)


def test_a_29_bit_cob_id_is_named(tmp_path):
    eds = tmp_path / "wide.eds"
    text = (ROOT / "drivers" / "dc_load.eds").read_text()
    head, tpdo = text.split("[1800sub1]", 1)
    base = re.search(r"DefaultValue=\$NODEID\+(\w+)", tpdo)      # CiA 301: bit 29, a 29-bit ID
    tpdo = tpdo.replace(base.group(0), f"DefaultValue=$NODEID+{int(base.group(1), 0) | 1 << 29:#x}")
    eds.write_text(head + "[1800sub1]" + tpdo)
    with pytest.raises(ConfigError) as err:
        load_mapping(mapping_with(tmp_path, {"cia402": {"eds": str(eds), "node": 2}}))
    assert "wide.eds" in str(err.value) and "0x1800" in str(err.value) and "29-bit" in str(err.value), \
        str(err.value)


@pytest.mark.parametrize("old, new, words", [
    ("SYNC", "SYNX", "other.dbc has no frame SYNC"),
    (" SG_ Counter : 0|8@1+ (1,0) [1|240]", " SG_ Count : 0|8@1+ (1,0) [1|240]",
     "SYNC must have the signals Counter"),
    ('130 "RESET_COMMUNICATION"', '130 "RESET_COMM"', "NMT.Command has no value RESET_COMMUNICATION"),
])
def test_a_dbc_without_the_hosts_sync_and_nmt_is_named(tmp_path, old, new, words):
    dbc = tmp_path / "other.dbc"
    text = (ROOT / "drivers" / "bench.dbc").read_text(encoding="latin-1")
    assert old in text
    dbc.write_text(text.replace(old, new), encoding="latin-1")
    m = mapping_with(tmp_path, {"cia402": {"eds": str(ROOT / "drivers" / "dc_load.eds"), "node": 2}})
    data = yaml.safe_load(m.read_text())
    data["dbc"] = str(dbc)
    m.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        load_mapping(m)
    text = str(err.value)
    assert "m.yaml" in text and "dbc" in text and words in text and "\n" not in text, text
