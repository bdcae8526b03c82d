"""A run manifest whose tick inputs (hil.host.inputs) are not what ``hil run`` writes: one line
naming the manifest and the record, exit 2, before any tick is replayed."""

import json

import pytest

from hil.cli import main

GOOD = {"tick": 10, "kind": "stop", "reason": "OPERATOR_STOP", "text": "SIGINT"}
ROWS = {
    "not a record": ["SIGINT"],
    "kind unknown": [{**GOOD, "kind": "pause"}],
    "reason unknown": [{**GOOD, "reason": "TIRED"}],
    "tick negative": [{**GOOD, "tick": -1}],
    "tick not a number": [{**GOOD, "tick": "10"}],
    "text missing": [{k: v for k, v in GOOD.items() if k != "text"}],
}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("inputs") / "run"
    assert main(["sil", "--mechanical", "--trace", "--duration", "0.3", "--out", str(out),
                 "--no-figures"]) == 0
    return out


@pytest.mark.parametrize("what", ROWS)
def test_a_bad_input_record_is_named(fails, recorded, tmp_path, what):
    m = json.loads((recorded / "manifest.json").read_text())
    m["inputs"] = [GOOD, *ROWS[what]]          # the bad one is the second record
    bad = tmp_path / "manifest.json"
    bad.write_text(json.dumps(m))
    fails(["replay", "check", recorded / "frames.blf", "--manifest", bad], str(bad), "inputs[1]")
