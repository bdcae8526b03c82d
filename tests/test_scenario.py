"""Fault scenarios: schedule semantics and the one-line refusal of a bad scenario."""

import pytest

from hil.errors import ConfigError
from hil.scenario import load_scenario


def write(tmp_path, events, name="s.yaml"):
    p = tmp_path / name
    p.write_text("description: test\nevents:\n" + "".join(f"  - {e}\n" for e in events))
    return p


def test_mask_and_reconfiguration_follow_the_schedule(tmp_path):
    p = write(tmp_path, ["{t: 1, open_phases: [1]}", "{t: 2, open_phases: [3]}",
                         "{t: 3, reconfigure: true}", "{t: 4, close_phases: [1, 3]}",
                         "{t: 5, reconfigure: false}"])
    s = load_scenario(p, duration=10)
    # bit 0 = phase 1, bit 2 = phase 3
    assert [s.open_mask_at(t) for t in (0.5, 1.0, 2.5, 4.0)] == [0, 0b00001, 0b00101, 0]
    assert [s.reconfigured_at(t) for t in (2.9, 3.0, 4.5, 5.0)] == [False, True, True, False]


@pytest.mark.parametrize("events, key, words", [
    (["{t: 1, open_phases: [6]}"], "events[0].open_phases[0]", "expected <= 5"),
    (["{t: 1, open_phases: [0]}"], "events[0].open_phases[0]", "expected >= 1"),
    (["{t: 1, open_phases: [1, 2]}", "{t: 2, open_phases: [4]}"], "events[1].open_phases",
     "3 open phases is beyond the drive's fault tolerance"),
    (["{t: 200, reconfigure: true}"], "events[0].t", "outside the cycle (0-120 s)"),
    (["{t: 5, reconfigure: true}", "{t: 4, open_phases: [1]}"], "events[1].t", "before the previous"),
    (["{t: 5, open_phases: [1], reconfigure: true}"], "events[0]", "exactly one of"),
    (["{t: -1, open_phases: [1]}"], "events[0].t", "expected >= 0"),
    (["{t: 1, comm: babble}"], "events[0]", "unknown fault 'babble' (known: none, drop, delay"),
])
def test_bad_scenarios_are_refused_with_the_key(tmp_path, events, key, words):
    p = write(tmp_path, events)
    with pytest.raises(ConfigError) as err:
        load_scenario(p, duration=120)
    assert f"{p}: {key}: " in str(err.value) and words in str(err.value)


def test_comm_events_take_the_dbc_fault_names(tmp_path):
    p = write(tmp_path, ["{t: 1, comm: delay, target: drive, value: 3, duration: 100}",
                         "{t: 2, comm: none}"])
    s = load_scenario(p, duration=10)
    assert [(e.comm, e.target, e.value, e.duration) for e in s.events] == [
        ("delay", "drive", 3, 100), ("none", "both", 1, 0)]


def test_shipped_scenarios_load_within_the_maneuver():
    for name in ("healthy", "open_phase_1", "open_phases_1_3"):
        load_scenario(name, duration=120.0)
