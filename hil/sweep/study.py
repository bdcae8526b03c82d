"""A study file: the base run and the axes, expanded into points with their resolved inputs.

A point's inputs are everything that decides its result: the command, the loop delay, the run
options and the full texts of the profiles it runs on (base profiles with the study's values
written into them). Its key hashes those inputs and the program's code, so a cached result is
reused exactly when nothing that could change it has changed.

Study file (YAML)::

    description: what the study asks
    base:                       # one run; every key optional
      command: sil              # sil | simulate
      mechanical: true          # sil: ideal torque loops (false: the 5-phase electrical model)
      cycle: maneuver_120s
      scenario: open_phase_1    # or nothing (healthy)
      estimator: model          # model | derivative
      delay: 0                  # extra loop delay, ticks (hil sil --delay)
      duration: 30              # s of cycle
      profiles:                 # any profile value: KIND.dotted.key (KIND: ship bench host cycle scenario)
        host.supervisor.link_timeout_ticks: 8
    axes:                       # a base key or a profile value → its values
      estimator: [model, derivative]
      delay: [0, 2, 4]
      scenario.events[0].t: [20, 25, 30]    # a fault's time
      host.rate_hz: {min: 500, max: 2000}    # random sampling only: uniform in the range
    sampling: {method: grid}    # or {method: random, points: 40, seed: 1}
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import random
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from hil.config import load_yaml
from hil.errors import ConfigError
from hil.profiles import resolve
from hil.session.config import SOURCE_KINDS, session_from_manifest

COMMANDS = ("sil", "simulate")
ESTIMATORS = ("model", "derivative")
OPTIONS = {  # base key → (what it must be, its default)
    "command": ("sil or simulate", "sil"),
    "mechanical": ("true or false", True),
    "cycle": ("a cycle name or path", "maneuver_120s"),
    "scenario": ("a scenario name or path, or nothing", None),
    "estimator": ("model or derivative, or nothing (the host profile's)", None),
    "delay": ("an integer 0-50 (ticks)", 0),
    "duration": ("a number of seconds > 0, or nothing (the whole cycle)", None),
}
MAX_POINTS = 100_000       # a study beyond this is a typo in an axis, not a plan
_KEY_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


@dataclass(frozen=True)
class Point:
    index: int
    values: dict          # axis → value (as the study file gives it)
    inputs: dict          # command, delay, options, sources: all a worker needs
    key: str              # hash of inputs + code


@dataclass(frozen=True)
class Study:
    path: Path
    name: str
    description: str
    axes: tuple[str, ...]
    points: tuple[Point, ...]


def load_study(path: str | Path) -> Study:
    """Read, check and expand a study file (each mistake a one-line ConfigError)."""
    path = Path(path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(path, None, "expected a mapping with base, axes and sampling")
    _only(data, ("description", "base", "axes", "sampling"), path, "")
    base = data.get("base") or {}
    if not isinstance(base, dict):
        raise ConfigError(path, "base", "expected a mapping")
    _only(base, tuple(OPTIONS) + ("profiles",), path, "base.")
    profiles = base.get("profiles") or {}
    if not isinstance(profiles, dict):
        raise ConfigError(path, "base.profiles", "expected a mapping of KIND.key: value")
    options = {k: base.get(k, default) for k, (_, default) in OPTIONS.items()}
    for k, v in options.items():
        _check_option(k, v, path, f"base.{k}")
    for k in profiles:
        _profile_key(str(k), path, f"base.profiles.{k}")
    axes = data.get("axes") or {}
    if not isinstance(axes, dict) or not axes:
        raise ConfigError(path, "axes", "expected a mapping of at least one axis to its values")
    for name in axes:
        if str(name) not in OPTIONS:
            _profile_key(str(name), path, f"axes.{name}")
    combos = expand(axes, data.get("sampling"), path)
    code = code_version()
    points = []
    for i, values in enumerate(combos):
        inputs = resolve_point(options, profiles, values, path, i)
        points.append(Point(i, values, inputs, point_key(inputs, code)))
    desc = data.get("description", "")
    return Study(path, path.stem, str(desc or ""), tuple(map(str, axes)), tuple(points))


def expand(axes: dict, sampling: Any, path: Path) -> list[dict]:
    """The axes' combinations: every one (grid, in the file's order, the last axis fastest) or
    ``points`` drawn with ``seed`` (random: a list is a choice, {min, max} a uniform range)."""
    sampling = {"method": "grid"} if sampling is None else sampling
    if not isinstance(sampling, dict):
        raise ConfigError(path, "sampling", "expected {method: grid} or {method: random, points: N, seed: S}")
    method = sampling.get("method", "grid")
    if method == "grid":
        _only(sampling, ("method",), path, "sampling.")
        lists = {}
        for name, vals in axes.items():
            if not isinstance(vals, list) or not vals:
                raise ConfigError(path, f"axes.{name}", "a grid axis is a non-empty list of values")
            lists[str(name)] = vals
        n = 1
        for vals in lists.values():
            n *= len(vals)
        if n > MAX_POINTS:
            raise ConfigError(path, "axes", f"{n:,} points is beyond {MAX_POINTS:,}")
        return [dict(zip(lists, combo)) for combo in itertools.product(*lists.values())]
    if method == "random":
        _only(sampling, ("method", "points", "seed"), path, "sampling.")
        n, seed = sampling.get("points"), sampling.get("seed")
        for key, v in (("points", n), ("seed", seed)):
            if isinstance(v, bool) or not isinstance(v, int):
                raise ConfigError(path, f"sampling.{key}", f"expected an integer, got {v!r}")
        if not 1 <= n <= MAX_POINTS:
            raise ConfigError(path, "sampling.points", f"expected 1-{MAX_POINTS:,}, got {n}")
        for name, vals in axes.items():
            if isinstance(vals, dict):
                _only(vals, ("min", "max"), path, f"axes.{name}.")
                lo, hi = vals.get("min"), vals.get("max")
                if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (lo, hi)) \
                        or not lo <= hi:
                    raise ConfigError(path, f"axes.{name}", f"expected numbers min <= max, got {vals}")
            elif not isinstance(vals, list) or not vals:
                raise ConfigError(path, f"axes.{name}", "expected a list of values or {min, max}")
        rng = random.Random(seed)
        out = []
        for _ in range(n):
            out.append({str(name): (rng.uniform(v["min"], v["max"]) if isinstance(v, dict)
                                    else rng.choice(v)) for name, v in axes.items()})
        return out
    raise ConfigError(path, "sampling.method", f"expected grid or random, got {method!r}")


def resolve_point(base: dict, profiles: dict, values: dict, path: Path, index: int) -> dict:
    """One point's inputs: base options and profiles with the point's values set, checked by
    building its session (a bad value names the study file, the point and the key)."""
    options = dict(base)
    overrides = dict(profiles)
    for name, v in values.items():
        if name in OPTIONS:
            options[name] = v
        else:
            overrides[name] = v
    where = f"point {index} ({', '.join(f'{k}={v}' for k, v in values.items())})"
    for k in OPTIONS:
        _check_option(k, options[k], path, f"{where}: {k}")
    try:
        paths = {"ship": resolve("ship", ""), "bench": resolve("bench", ""),
                 "host": resolve("host", ""), "cycle": resolve(options["cycle"], "cycles")}
        if options["scenario"]:
            paths["scenario"] = resolve(options["scenario"], "scenarios")
    except ConfigError as exc:
        raise ConfigError(path, where, str(exc)) from None
    data = {kind: load_yaml(p) for kind, p in paths.items()}
    for name, v in overrides.items():
        kind, parts = _profile_key(name, path, f"{where}: {name}")
        if kind not in data:
            raise ConfigError(path, f"{where}: {name}", f"the point has no {kind} profile "
                                                        "(name a scenario in base or an axis)")
        _set(data[kind], parts, v, path, f"{where}: {name}")
    sources = {kind: {"path": Path(paths[kind]).name,
                      "text": yaml.safe_dump(data[kind], sort_keys=False, allow_unicode=True)}
               for kind in paths}
    run_options = {"estimator": options["estimator"], "duration": options["duration"],
                   "mechanical": bool(options["mechanical"])}
    inputs = {"command": options["command"], "delay": options["delay"],
              "options": run_options, "sources": sources}
    try:
        session_from_manifest(inputs, where)
    except ConfigError as exc:
        raise ConfigError(path, where, f"{exc.key + ': ' if exc.key else ''}{exc.reason}") from None
    return inputs


def point_key(inputs: dict, code: str) -> str:
    blob = json.dumps({"inputs": inputs, "code": code}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the program's sources (hil and its drivers, with the DBC, the EDS and the
    mappings): a code change invalidates the cache."""
    import enps_drivers
    h = hashlib.sha256()
    for package in (Path(__file__).resolve().parents[1], Path(enps_drivers.__file__).parent):
        files = sorted(f for f in package.rglob("*") if f.suffix in (".py", ".dbc", ".eds", ".yaml"))
        for f in files:
            h.update(f"{package.name}/{f.relative_to(package).as_posix()}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _check_option(key: str, v: Any, path: Path, where: str) -> None:
    name = key.rsplit(" ", 1)[-1]
    ok = {
        "command": v in COMMANDS,
        "mechanical": isinstance(v, bool),
        "cycle": isinstance(v, str) and bool(v),
        "scenario": v is None or (isinstance(v, str) and bool(v)),
        "estimator": v is None or v in ESTIMATORS,
        "delay": isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 50,
        "duration": v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0),
    }[name]
    if not ok:
        raise ConfigError(path, where, f"expected {OPTIONS[name][0]}, got {v!r}")


def _only(data: dict, allowed: tuple, path: Path, prefix: str) -> None:
    unknown = sorted(set(map(str, data)) - set(allowed))
    if unknown:
        raise ConfigError(path, prefix + unknown[0], f"unknown key (expected one of: {', '.join(allowed)})")


def _profile_key(name: str, path: Path, where: str) -> tuple[str, list]:
    """'host.supervisor.link_timeout_ticks' → ('host', ['supervisor', 'link_timeout_ticks']);
    'scenario.events[0].t' → ('scenario', ['events', 0, 't'])."""
    kind, _, rest = name.partition(".")
    if kind not in SOURCE_KINDS or not rest:
        raise ConfigError(path, where, f"unknown axis: expected one of {', '.join(OPTIONS)} or "
                                       f"KIND.key with KIND one of {', '.join(SOURCE_KINDS)}")
    parts: list = []
    for part in rest.split("."):
        m = _KEY_PART.match(part)
        if not m:
            raise ConfigError(path, where, f"cannot read the key part {part!r}")
        parts.append(m.group(1))
        parts += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return kind, parts


def _set(data: Any, parts: list, value: Any, path: Path, where: str) -> None:
    """Set a value of a profile: a new key only at the end of an existing path (the profile's
    own check then says whether it is one)."""
    node = data
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        present = (isinstance(node, dict) and (p in node or (last and isinstance(p, str)))) or \
                  (isinstance(node, list) and isinstance(p, int) and p < len(node))
        if not present:
            raise ConfigError(path, where, f"no such key in the profile ({'.'.join(map(str, parts[:i + 1]))})")
        if last:
            node[p] = copy.deepcopy(value)
        else:
            node = node[p]
