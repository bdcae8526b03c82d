"""hil.config: YAML → frozen dataclasses with one-line errors naming file and key."""

from dataclasses import dataclass

import pytest

from hil.config import build, load_yaml, param
from hil.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    d: float = param(unit="m", gt=0)


@dataclass(frozen=True)
class Outer:
    mass: float = param(unit="kg", gt=0)
    blades: int = param(4, ge=2, le=7)
    inner: Inner = param(Inner(1.0))
    curve: tuple[float, ...] = param((), ge=0)


def test_build_nested_and_defaults():
    o = build(Outer, {"mass": 351000, "inner": {"d": 0.9}, "curve": [0, 1.5]}, "ship.yaml")
    assert o == Outer(351000.0, 4, Inner(0.9), (0.0, 1.5))
    assert isinstance(o.mass, float)


@pytest.mark.parametrize("data, message", [
    ({}, "ship.yaml: mass: missing"),
    ({"mass": -3}, "ship.yaml: mass: expected > 0 kg, got -3"),
    ({"mass": "heavy"}, "ship.yaml: mass: expected a number in kg, got str 'heavy'"),
    ({"mass": "9.5e6"}, "ship.yaml: mass: expected a number in kg, got str '9.5e6' (YAML 1.1 reads"),
    ({"mass": float("nan")}, "ship.yaml: mass: expected a finite number, got nan"),
    ({"mass": 1, "blades": 2.5}, "ship.yaml: blades: expected an integer, got float 2.5"),
    ({"mass": 1, "blades": True}, "ship.yaml: blades: expected an integer, got bool"),
    ({"mass": 1, "inner": {"d": 0}}, "ship.yaml: inner.d: expected > 0 m, got 0"),
    ({"mass": 1, "curve": [1, -1]}, "ship.yaml: curve[1]: expected >= 0, got -1"),
    ({"mass": 1, "mas": 2}, "ship.yaml: mas: unknown key"),
    ([1, 2], "ship.yaml: expected a mapping, got list"),
])
def test_errors_name_file_and_key(data, message):
    with pytest.raises(ConfigError) as err:
        build(Outer, data, "ship.yaml")
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


def test_load_yaml_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: not valid YAML: line \d"):
        load_yaml(bad)
    with pytest.raises(ConfigError, match="no such file"):
        load_yaml(tmp_path / "missing.yaml")
    unsafe = tmp_path / "unsafe.yaml"
    unsafe.write_text("a: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_yaml(unsafe)


def test_duplicate_keys_are_refused_naming_the_key_and_both_lines(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text("a: 1\nb:\n  c: 2\n  c: 3\n")
    with pytest.raises(ConfigError) as err:
        load_yaml(p)
    assert str(err.value) == f"{p}: key 'c' given twice (lines 3 and 4)"
    merged = tmp_path / "merge.yaml"   # a merge key is meant to be overridden
    merged.write_text("base: &b {x: 1}\nuse:\n  <<: *b\n  x: 2\n")
    assert load_yaml(merged)["use"] == {"x": 2}


def test_per_item_bounds_of_fixed_length_tuples():
    from hil.config import bounds

    @dataclass(frozen=True)
    class Points:
        p: tuple[tuple[float, float], ...] = param(items=(bounds(unit="s", ge=0, le=10),
                                                          bounds(unit="rpm", ge=-5, le=5)))

    assert build(Points, {"p": [[0, -5], [10, 5]]}, "c.yaml").p == ((0.0, -5.0), (10.0, 5.0))
    with pytest.raises(ConfigError, match=r"c.yaml: p\[1\]\[0\]: expected <= 10 s, got 11"):
        build(Points, {"p": [[0, 0], [11, 0]]}, "c.yaml")
    with pytest.raises(ConfigError, match=r"c.yaml: p\[0\]\[1\]: expected >= -5 rpm, got -6"):
        build(Points, {"p": [[0, -6]]}, "c.yaml")


def test_an_integer_beyond_any_float_is_refused_not_an_overflow():
    with pytest.raises(ConfigError, match=r"mass: expected a finite number, got ~1e400"):
        build(Outer, {"mass": 10 ** 400}, "ship.yaml")
    with pytest.raises(ConfigError, match=r"blades: expected <= 7, got ~1e30"):
        build(Outer, {"mass": 1, "blades": 10 ** 30}, "ship.yaml")


def _profile_numbers():
    """(class, field, metadata) of every number a profile file or command line can set:
    every field reachable from the classes that hil.config.build reads files into."""
    import dataclasses
    import typing

    from hil.bench.profile import BenchParams
    from hil.cycles import CycleFile
    from hil.host.config import HostFile
    from hil.scenario import ScenarioFile
    from hil.ship.profile import ShipProfile
    from hil.simulate import SimOptions

    seen, out = set(), []

    def walk(tp):
        for arg in typing.get_args(tp):
            walk(arg)
        if dataclasses.is_dataclass(tp) and tp not in seen:
            seen.add(tp)
            hints = typing.get_type_hints(tp)
            for f in dataclasses.fields(tp):
                if not f.init:
                    continue
                leaf = hints[f.name]
                while typing.get_args(leaf) and not dataclasses.is_dataclass(leaf):
                    args = [a for a in typing.get_args(leaf) if a not in (type(None), Ellipsis)]
                    if dataclasses.is_dataclass(args[0]) or typing.get_origin(leaf) is typing.Literal:
                        break
                    leaf = args[0]
                if leaf in (int, float):
                    out.append((tp.__name__, f.name, f.metadata))
                walk(hints[f.name])

    for root in (ShipProfile, BenchParams, HostFile, ScenarioFile, CycleFile, SimOptions):
        walk(root)
    return out


def test_every_profile_number_has_a_lower_and_an_upper_bound_and_a_reason():
    numbers = _profile_numbers()
    assert len(numbers) > 60   # the walk found the machines, the ship, the host, the schedule
    unbounded = []
    for cls, name, meta in numbers:
        for m in meta.get("items") or (meta,):
            low = m.get("gt") is not None or m.get("ge") is not None
            high = m.get("lt") is not None or m.get("le") is not None
            if not (low and high):
                unbounded.append(f"{cls}.{name}")
        if not meta.get("doc"):
            unbounded.append(f"{cls}.{name} (no doc)")
    assert unbounded == []
