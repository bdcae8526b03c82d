"""Not letting anyone in: the host acts only on the feedback IDs it consumes; BENCH_CTRL works
only on the emulator and only when it was started with accept_bench_ctrl; YAML is loaded
without Python object tags; a run manifest cannot make the program write outside its own
temporary directory. (docs/design/protocol.md: BENCH_CTRL is "emulator-only"; its DBC comment:
"A real bench ignores it".)"""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.lab import fault_matrix as fm
from enps_drivers.harness import Harness
from enps_drivers.host import HostDrivers
from hil.cli import main
from hil.errors import ConfigError, HilError
from hil.session.config import session_from_manifest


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


def test_each_bench_ctrl_obeyed_is_logged(session):
    emu = fm.fresh_emulator(session)
    emu.handle(Harness().comm_fault("drop", "load", 3, 50), 7)
    emu.handle(Harness().phase_mask(0b10001), 8)
    assert emu.counts.bench_ctrl_applied == 2 and not emu.counts.bench_ctrl_refused
    assert emu.counts.log == [(7, "BENCH_CTRL: DROP LOAD 1 frame in 3, from tick 7 until tick 57"),
                              (8, "BENCH_CTRL: open-phase mask 10001")]


CODES = {name: {str(v): k for k, v in fm.PROTOCOL.frame("BENCH_CTRL").signal(name).choices.items()}
         for name in ("CommFault", "CommTarget")}


@pytest.mark.parametrize("frame, counted, words", [
    # hil/scenario.py: a 5-phase machine keeps smooth torque with at most 2 phases open
    (Harness().phase_mask(0b00111), "open phases", "3 asked (mask 00111)"),
    (Harness().phase_mask(0b11111), "open phases", "5 asked (mask 11111)"),
    # a scenario event does one thing
    (Harness().control(mask=0b00001, apply=1, fault=CODES["CommFault"]["SILENT"],
                       target=CODES["CommTarget"]["BOTH"]), "phases and a comm fault", "SILENT"),
    # a scenario's comm fault hits the drive, the load or both
    (Harness().comm_fault("silent", "none"), "target", "got 'none'"),
])
def test_a_bench_ctrl_beyond_what_a_scenario_may_ask_is_refused_and_counted(session, frame,
                                                                           counted, words):
    emu = fm.fresh_emulator(session)
    emu.handle(frame, 3)
    assert emu.counts.bench_ctrl_refused == {counted: 1} and emu.counts.bench_ctrl_applied == 0
    assert emu.open_mask == 0 and emu.faults.active is None
    (tick, text), = emu.counts.log
    assert tick == 3 and text.startswith("BENCH_CTRL refused: ") and words in text


def test_phases_opened_by_another_node_are_in_the_hosts_final_status(session, tmp_path):
    # another node on the bus, within what a scenario may ask: obeyed, and the host tells
    host, seen = fm.lockstep(session, tmp_path / "log.blf",
                             at_onset=fm.stranger(lambda h: h.phase_mask(0b11000)))
    assert seen["emulator"].counts.bench_ctrl_applied == 1
    assert host.mode.name == "SAFE" and host.failed
    assert host.reason == (f"cycle complete; bench changed from outside the run: phase(s) 4+5 "
                           f"open, not by the scenario (from tick {seen['onset'] + 2})")
    assert (seen["onset"] + 2, "drive reports phase(s) 4+5 open, which the scenario does not "
                               "open") in host.events


def test_three_phases_asked_by_another_node_change_nothing(session, tmp_path):
    host, seen = fm.lockstep(session, tmp_path / "log.blf",
                             at_onset=fm.stranger(lambda h: h.phase_mask(0b00111)))
    assert seen["emulator"].counts.bench_ctrl_refused == {"open phases": 1}
    assert host.reason == "cycle complete" and not host.failed and seen["reporting"] == 0


def test_phases_the_scenario_opens_are_not_reported(tmp_path):
    scenario = tmp_path / "two_phases.yaml"
    scenario.write_text("description: phases 2 and 5 open at 0.5 s\n"
                        "events:\n  - {t: 0.5, open_phases: [2, 5]}\n", encoding="utf-8")
    s = fm.short_session(fm.CYCLE_S, tmp_path, scenario=str(scenario))
    host, seen = fm.lockstep(s, tmp_path / "log.blf")
    assert seen["emulator"].open_mask == 0b10010 and seen["reporting"] > 0
    assert host.reason == "cycle complete" and not host.failed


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
