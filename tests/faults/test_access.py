"""Not letting anyone in: the host acts only on the feedback IDs it consumes; BENCH_CTRL works
only on the emulator and only when it was started with accept_bench_ctrl; YAML is loaded
without Python object tags; a run manifest cannot make the program write outside its own
temporary directory. (docs/design/protocol.md: BENCH_CTRL is "emulator-only"; its DBC comment:
"A real bench ignores it".)"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.lab import fault_matrix as fm
from drivers.harness import Harness
from drivers.host import HostDrivers
from hil.cli import main
from hil.errors import ConfigError, HilError
from hil.session import session_from_manifest


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return fm.short_session(fm.CYCLE_S, tmp_path_factory.mktemp("access"))


def test_host_ignores_commands_stops_and_fault_injection_from_the_bus():
    host = HostDrivers()
    other = HostDrivers()      # a second "host" on the bus: its frames are valid, but not for us
    frames = [other.command(5, 10.0, 1.0, True, True, False), other.estop("OPERATOR"),
              Harness().comm_fault("silent", "both")]
    for m in frames:
        assert host.receive(m, 0).name == "NOT_CONSUMED"
    fb = host.feedback(0)
    assert fb.drive.speed is None and fb.load.torque is None


@pytest.mark.parametrize("accept", [False, True])
def test_bench_ctrl_acts_only_on_an_emulator_that_accepts_it(session, accept):
    emu = fm.fresh_emulator(session, accept_bench_ctrl=accept)
    harness = Harness()
    emu.handle(harness.comm_fault("silent", "both"), 0)
    emu.handle(harness.phase_mask(0b00101), 1)
    if accept:
        assert emu.counts.bench_ctrl_applied == 2 and emu.open_mask == 0b00101
        assert emu.faults.active is not None
    else:
        assert emu.counts.bench_ctrl_ignored == 2 and emu.open_mask == 0
        assert emu.faults.active is None
        # and it still answers the host normally
        out = emu.handle(HostDrivers().command(2, 0.0, 0.0, False, False, False), 2)
        assert {m.arbitration_id for m in out} >= {fm.DRIVE_FB, fm.LOAD_FB}


def test_yaml_python_tags_are_refused(tmp_path):
    marker = tmp_path / "pwned"
    p = tmp_path / "ship.yaml"
    p.write_text(f"!!python/object/apply:pathlib.Path.touch [!!python/object/apply:pathlib.Path ['{marker}']]\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        from hil.ship.profile import load_ship
        load_ship(p)
    assert not marker.exists()
    assert main(["sil", "--ship", str(p), "--out", str(tmp_path / "o")]) == 2
    assert not marker.exists()


def test_a_manifest_cannot_write_outside_its_temporary_directory(tmp_path):
    outside = tmp_path / "outside"
    text = (Path(__file__).resolve().parents[2] / "profiles" / "ship.yaml").read_text()
    manifest = {"options": {}, "sources": {
        f"../../../../../../..{outside}": {"path": "evil.yaml", "text": text}}}
    try:
        session_from_manifest(manifest)
    except (HilError, KeyError):
        pass
    assert not (outside / "evil.yaml").exists()
