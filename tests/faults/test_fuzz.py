"""Fuzzing (hypothesis): random frames into the codec and both nodes never raise and never put
a value outside the DBC's ranges into use; random and malformed profiles and scenarios end in
one ConfigError line (exit 2 through hil.cli.main), never a traceback and never a run built
from nonsense. Ranges: drivers/README.md signal tables (DBC min/max)."""

from __future__ import annotations

import math
from pathlib import Path

import can
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.lab import fault_matrix as fm
from enps_drivers.dbc import load_protocol
from enps_drivers.host import HostDrivers
from hil.cli import main
from hil.errors import ConfigError
from hil.session.config import open_session

PROTOCOL = load_protocol()
IDS = [f.frame_id for f in PROTOCOL.frames]
PROFILES = Path(__file__).resolve().parents[2] / "profiles"

frames = st.builds(
    lambda ident, data, ext, rtr, err, fd: can.Message(
        arbitration_id=ident, data=data, dlc=len(data), is_extended_id=ext, is_remote_frame=rtr,
        is_error_frame=err, is_fd=fd, check=False),
    st.one_of(st.sampled_from(IDS), st.integers(0, (1 << 11) - 1),
              st.integers(0, (1 << 29) - 1)),
    st.binary(min_size=0, max_size=8), st.booleans(), st.booleans(), st.booleans(), st.booleans())


def _in_range(frame_name: str, values: dict) -> bool:
    spec = PROTOCOL.frame(frame_name)
    return all(s.minimum - 1e-9 <= values[s.name] <= s.maximum + 1e-9
               for s in spec.signals if s.minimum is not None and s.maximum is not None)


@settings(max_examples=150, deadline=None)
@given(st.lists(frames, min_size=1, max_size=20))
def test_random_frames_into_the_host_never_raise_nor_use_bad_values(msgs):
    drivers = HostDrivers()
    for k, m in enumerate(msgs):
        drivers.receive(m, k)
        r = drivers.last_reception
        if r.verdict.name == "GOOD":
            assert not (m.is_extended_id or m.is_remote_frame or m.is_error_frame or m.is_fd)
            assert len(m.data) == 8 and _in_range(r.frame, r.values)
        fb = drivers.feedback(k)
        for x in (fb.drive.speed, fb.drive.torque, fb.load.torque, fb.load.i_a):
            assert x is None or math.isfinite(x)


@pytest.fixture(scope="module")
def emulator_factory(tmp_path_factory):
    session = fm.short_session(fm.CYCLE_S, tmp_path_factory.mktemp("fuzz"))
    return lambda: fm.fresh_emulator(session, accept_bench_ctrl=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(frames, min_size=1, max_size=20))
def test_random_frames_into_the_emulator_never_raise_nor_move_it(emulator_factory, msgs):
    emu = emulator_factory()
    for k, m in enumerate(msgs):
        out = emu.handle(m, k)
        if emu.node.command is not None:       # only a good HOST_CMD is a command
            assert m.arbitration_id == PROTOCOL.frame("HOST_CMD").frame_id and len(m.data) == 8
        assert all(len(a.data) == 8 for a in out)
    assert emu.counts.bench_ctrl_applied == 0 and emu.open_mask == 0


# --- configuration files ------------------------------------------------------------------------
NASTY = st.one_of(st.none(), st.text(max_size=5), st.booleans(), st.just([]), st.just({}),
                  st.sampled_from([math.nan, math.inf, -math.inf, -1, 0, -1e308, 1e308, 10**30,
                                   -(10**30), 1e-320, "1e6", "nan"]))


def _paths(tree, prefix=()):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _paths(v, prefix + (k,))
    else:
        yield prefix


def _mutate(tree, path, value):
    node = tree
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


HOST = yaml.safe_load((PROFILES / "host.yaml").read_text())
HOST_PATHS = list(_paths(HOST))


def _check_session_or_config_error(tmp_path, **files):
    paths = {}
    for kind, tree in files.items():
        p = tmp_path / f"{kind}.yaml"
        p.write_text(yaml.safe_dump(tree) if not isinstance(tree, str) else tree)
        paths[kind] = str(p)
    try:
        s = open_session(mechanical=True, **paths)
    except ConfigError as exc:
        text = str(exc)
        assert "\n" not in text and any(v in text for v in paths.values()), text
        return None
    # a session that opens holds only sane numbers
    st_ = s.settings
    for x in (st_.dt, st_.emulation.k, st_.emulation.tl_max, st_.supervisor.overspeed,
              st_.supervisor.ramp_rate):
        assert math.isfinite(x) and x > 0
    return s


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(HOST_PATHS), NASTY, st.booleans())
def test_malformed_host_profiles_are_one_config_error(tmp_path, path, value, unknown):
    import copy
    tree = copy.deepcopy(HOST)
    _mutate(tree, path, value)
    if unknown:
        tree["surprise"] = 1
    _check_session_or_config_error(tmp_path, host=tree)


EVENT = st.fixed_dictionaries({}, optional={
    "t": NASTY | st.floats(-10, 200), "open_phases": NASTY | st.lists(st.integers(-1, 7), max_size=4),
    "close_phases": NASTY, "reconfigure": NASTY, "comm": NASTY | st.sampled_from(["drop", "delay", "boom"]),
    "target": NASTY | st.sampled_from(["drive", "load", "both"]), "value": NASTY | st.integers(-5, 70000),
    "duration": NASTY, "bogus": NASTY})


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(st.fixed_dictionaries({"description": st.text(max_size=5),
                                        "events": st.lists(EVENT, max_size=4)}), NASTY))
def test_malformed_scenarios_are_one_config_error(tmp_path, scenario):
    p = tmp_path / "scenario.yaml"
    p.write_text(yaml.safe_dump(scenario))
    try:
        s = open_session(mechanical=True, scenario=str(p))
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(p) in str(exc)
        return
    for e in s.scenario.events:
        assert math.isfinite(e.t) and 0 <= e.t <= s.cycle.duration


@pytest.mark.parametrize("text", [
    "rate_hz: .nan\n", "rate_hz: .inf\n", "rate_hz: -1000\n", "rate_hz: 1e400\n",
    "rate_hz: 1000\nsupervisor: {link_timeout_ticks: 0}\n", "rate_hz: [1, 2]\n",
    "record: {flush_interval_s: 3600}\n", "surprise: 1\n", "rate_hz: 1000\n  bad: indent\n",
    "!!python/object/apply:os.system ['true']\n",
])
def test_the_command_line_says_one_line_and_exits_2(tmp_path, capsys, text):
    p = tmp_path / "host.yaml"
    p.write_text(text)
    code = main(["run", "--bus", "virtual:fuzz-cli", "--host", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("hil: ") and str(p) in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()   # nothing started
