"""Bad driver mappings (--mapping FILE, the host profile's mapping key): one line naming the
file and the key, exit 2, before any frame is sent."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from hil.profiles import profiles_dir

DATA = Path(__file__).parents[1] / "drivers" / "data"
GOOD = (DATA / "other_bench_mapping.yaml").read_text()


@pytest.fixture
def mapping(tmp_path):
    """write(text) -> a mapping file with that text beside a copy of the example DBC."""
    shutil.copy(DATA / "other_bench.dbc", tmp_path / "other_bench.dbc")

    def write(text: str, name: str = "m.yaml") -> Path:
        p = tmp_path / name
        p.write_text(text)
        return p
    return write


BROKEN = [
    (GOOD.replace("INV_STATUS.Speed", "INV_STATUS.Sped"), "drive.speed", "Sped"),
    (GOOD.replace("INV_STATUS.Torque", "NOPE.Torque"), "drive.torque", "NOPE"),
    (GOOD.replace("speed_ref:", "sped_ref:"), "command.sped_ref", "unknown"),
    (GOOD.replace("dbc: other_bench.dbc", "dbc: absent.dbc"), "dbc", "absent.dbc"),
    (GOOD.replace("  INV_CMD.Mode: 2", "  INV_CMD.Mode: two"), "constants.INV_CMD.Mode", "number"),
    (GOOD + "colour: blue\n", "colour", "unknown key"),
]


@pytest.mark.parametrize("text,key,word", BROKEN)
@pytest.mark.parametrize("command", [["sil", "--mechanical", "--duration", "0.1", "--out", "OUT"],
                                     ["run", "--bus", "virtual:bad-mapping", "--out", "OUT"],
                                     ["demo", "--duration", "0.1", "--out", "OUT"],
                                     ["bench", "--bus", "virtual:bad-mapping", "--no-rt"],
                                     ["monitor", "--bus", "virtual:bad-mapping", "--duration", "1"],
                                     ["send", "--bus", "virtual:bad-mapping", "INV_CMD"]])
def test_a_broken_mapping_names_file_and_key(fails, mapping, tmp_path, command, text, key, word):
    path = mapping(text)
    argv = [tmp_path / "out" if a == "OUT" else a for a in command]
    fails([*argv, "--mapping", path], str(path), key, word)


def test_no_such_mapping_file(fails, tmp_path):
    fails(["sil", "--mapping", tmp_path / "none.yaml", "--out", tmp_path / "o"],
          "none.yaml", "no such file")


def test_the_host_profile_key_names_the_host_profile(fails, tmp_path):
    host = tmp_path / "host.yaml"
    host.write_text((profiles_dir() / "host.yaml").read_text() + "mapping: none.yaml\n")
    fails(["sil", "--host", host, "--out", tmp_path / "o"], str(host), "mapping", "none.yaml")


def test_a_broken_mapping_in_the_host_profile_names_the_mapping(fails, mapping, tmp_path):
    path = mapping(GOOD.replace("INV_STATUS.Speed", "INV_STATUS.Sped"))
    host = tmp_path / "host.yaml"
    host.write_text((profiles_dir() / "host.yaml").read_text() + f"mapping: {path.name}\n")
    fails(["sil", "--host", host, "--out", tmp_path / "o"], str(path), "drive.speed")


def test_replay_check_with_a_broken_mapping(fails, mapping, tmp_path):
    from hil.cli import main
    ramp = tmp_path / "ramp.yaml"
    ramp.write_text("description: ramp\npoints: [[0, 0], [0.1, 0], [0.3, 100]]\n")
    assert main(["sil", "--cycle", str(ramp), "--mechanical", "--trace", "--duration", "0.3",
                 "--no-figures", "--out", str(tmp_path / "run")]) == 0
    path = mapping(GOOD.replace("INV_STATUS.Speed", "INV_STATUS.Sped"))
    fails(["replay", "check", tmp_path / "run" / "frames.blf", "--mapping", path],
          str(path), "drive.speed")
