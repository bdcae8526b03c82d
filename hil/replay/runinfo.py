"""The manifest next to a trace, and the session it rebuilds (with profile overrides).

It also says whether a trace and a manifest are files of one run. A run records in its manifest,
once the frames file is closed, what it wrote (``"trace": {"file", "frames", "bytes"}``, or
``null`` for a run that wrote none), and ``"completed": false`` until the run has ended. The run's
own file beside its manifest must have the recorded size; a trace in the host's order (the run's
own file, or a conversion of it) must hold the recorded number of frames. A manifest without
these keys (an older run) is taken at its word.
"""

from __future__ import annotations

import hashlib
import json
import math
import typing
from dataclasses import dataclass
from pathlib import Path

from enps_drivers.mapping import load_mapping
from hil.errors import ConfigError
from hil.host.inputs import Input, from_records
from hil.host.config import EmulationFile
from hil.manifest import versions
from hil.profiles import resolve
from hil.session.config import Session, session_from_manifest, source

OVERRIDABLE = {"ship": "", "bench": "", "host": "", "cycle": "cycles", "scenario": "scenarios",
               "mapping": None}
# versions whose change can change a recomputed frame (the platform is reported, not blamed)
_VERSION_KEYS = ("hil", "python", "python-can", "cantools", "numpy", "scipy")
_ESTIMATORS = typing.get_args(typing.get_type_hints(EmulationFile)["estimator"])


def manifest_path(trace: Path, manifest: Path | None) -> Path:
    return Path(manifest) if manifest is not None else Path(trace).parent / "manifest.json"


def load_manifest(path: Path) -> dict:
    """Read a run manifest. :raises ConfigError: missing, not JSON, not an object."""
    if not path.is_file():
        raise ConfigError(path, None, "no run manifest here (give --manifest FILE)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(path, None, f"not a JSON run manifest: {exc}") from None
    if not isinstance(data, dict) or "sources" not in data:
        raise ConfigError(path, "sources", "not a run manifest of this program")
    for key, kind in (("sources", dict), ("options", dict), ("versions", dict), ("events", list)):
        if not isinstance(data.get(key, kind()), kind):
            raise ConfigError(path, key, f"expected a {'mapping' if kind is dict else 'list'}, "
                                         f"got {type(data[key]).__name__}")
    _check_options(data.get("options", {}), path)
    _check_events(data.get("events", []), path)
    _check_trace_record(data, path)
    return data


def _check_options(options: dict, path: Path) -> None:
    """The run options a replay rebuilds the host with (the command line's choices)."""
    est = options.get("estimator")
    if est is not None and est not in _ESTIMATORS:
        raise ConfigError(path, "options.estimator",
                          f"unknown estimator {est!r} (expected one of: {', '.join(_ESTIMATORS)})")
    d = options.get("duration")
    if d is not None and not (isinstance(d, (int, float)) and not isinstance(d, bool)
                              and math.isfinite(d) and d > 0):
        raise ConfigError(path, "options.duration", f"expected seconds > 0 or null, got {d!r}")
    for key in ("mechanical", "inject"):
        if not isinstance(options.get(key, False), bool):
            raise ConfigError(path, f"options.{key}", f"expected true or false, "
                                                      f"got {options[key]!r}")


def _check_events(events: list, path: Path) -> None:
    """The run's log: [tick, text] pairs (a replay gives stop requests back at their tick)."""
    for entry in events:
        ok = isinstance(entry, list) and len(entry) == 2 and isinstance(entry[1], str) and \
            isinstance(entry[0], int) and not isinstance(entry[0], bool) and entry[0] >= 0
        if not ok:
            raise ConfigError(path, "events", f"expected [tick, text] pairs, got {entry!r}")


def _check_trace_record(data: dict, path: Path) -> None:
    if not isinstance(data.get("completed", True), bool):
        raise ConfigError(path, "completed", f"expected true or false, got {data['completed']!r}")
    rec = data.get("trace")
    if rec is None:
        return
    ok = isinstance(rec, dict) and isinstance(rec.get("file"), str) and all(
        isinstance(rec.get(k), int) and not isinstance(rec.get(k), bool) and rec[k] >= 0
        for k in ("frames", "bytes"))
    if not ok:
        raise ConfigError(path, "trace", f"expected {{file, frames, bytes}} or null, got {rec!r}")




@dataclass(frozen=True)
class RunInfo:
    manifest: dict
    where: Path
    session: Session
    overridden: tuple[str, ...]          # profile kinds taken from the command line

    @property
    def recorded_frames(self) -> int | None:
        """Frames the run wrote to its trace, when its manifest says."""
        rec = self.manifest.get("trace")
        return rec["frames"] if rec else None

    def disagreement(self, trace: Path, size: int) -> str:
        """Why ``trace`` (``size`` bytes) and this manifest are not one run's files, before
        reading it ("" when nothing says so; see the module docstring)."""
        name = self.where.name
        if self.manifest.get("completed") is False:
            return f"{name} was never completed: its run did not end (crashed, or still running)"
        if "trace" not in self.manifest or not self._beside(trace):
            return ""
        rec = self.manifest["trace"]
        if rec is None:
            return f"{name} is of a run that wrote no frames (this file is another run's)"
        if trace.name != rec["file"] or size == rec["bytes"]:
            return ""
        if size < rec["bytes"]:
            return f"{size:,} of the {rec['bytes']:,} bytes its run wrote ({name}): cut short"
        return f"{size:,} bytes, its run wrote {rec['bytes']:,} ({name}): another run's frames?"

    def count_disagreement(self, frames: int) -> str:
        """Why a trace in the host's order, read to its end with ``frames`` frames, is not all
        the run wrote ("" when it is, or the manifest does not say)."""
        n = self.recorded_frames
        if n is None or frames == n:
            return ""
        if frames < n:
            return f"{frames:,} of the {n:,} frames its run wrote ({self.where.name})"
        return (f"{frames:,} frames, its run wrote {n:,} ({self.where.name}): "
                f"frames of another run?")

    def _beside(self, trace: Path) -> bool:
        try:
            return trace.parent.resolve() == self.where.parent.resolve()
        except OSError:
            return False

    @property
    def duration(self) -> float | None:
        return self.manifest.get("options", {}).get("duration")

    @property
    def dt(self) -> float:
        return self.session.settings.dt

    def tick_inputs(self) -> dict[int, tuple[Input, ...]]:
        """tick → the inputs the run's host took at that tick besides frames (stops, failures,
        the run's end), from the manifest.

        :raises ConfigError: a malformed ``inputs`` record
        """
        return from_records(self.manifest.get("inputs"), str(self.where))

    def config_differences(self, kinds: tuple[str, ...] | None = None) -> list[str]:
        """Profiles the replay uses that are not the recorded ones (hash by hash), of ``kinds``
        (None: all)."""
        rec = self.manifest.get("sources", {})
        out = []
        for kind, now in self.session.sources.items():
            if kinds is not None and kind not in kinds:
                continue
            was = rec.get(kind)
            if was is None:
                out.append(f"{kind} profile {now['path']} was not part of the run")
            elif kind not in self.overridden and \
                    was.get("sha256") != hashlib.sha256(now["text"].encode()).hexdigest():
                out.append(f"{kind} profile: the manifest's copy was edited after the run")
            elif was.get("sha256") != now["sha256"]:
                out.append(f"{kind} profile: recorded {Path(was.get('path', '?')).name} "
                           f"sha256 {str(was.get('sha256'))[:12]}, replayed {Path(now['path']).name} "
                           f"sha256 {now['sha256'][:12]}")
        for kind in rec.keys() - self.session.sources.keys():
            if kinds is None or kind in kinds:
                out.append(f"{kind} profile of the run is not used by the replay")
        return out

    def version_differences(self) -> list[str]:
        rec, now = self.manifest.get("versions", {}), versions()
        return [f"{key} {rec.get(key)} → {now.get(key)}" for key in _VERSION_KEYS
                if key in rec and rec.get(key) != now.get(key)]

    def notes(self) -> list[str]:
        """Facts worth a line that do not explain a difference by themselves."""
        out = []
        rec = self.manifest.get("versions", {})
        if rec.get("platform") and rec.get("platform") != versions().get("platform"):
            out.append(f"recorded on {rec['platform']}")
        for kind, was in self.manifest.get("sources", {}).items():
            if kind in self.overridden:
                continue
            p = Path(was.get("path", ""))
            try:
                changed = p.is_file() and source(kind, p)["sha256"] != was.get("sha256")
            except (OSError, UnicodeDecodeError):
                changed = False
            if changed:
                out.append(f"{p} changed since the run (the replay uses the manifest's copy)")
        return out


def _session(data: dict, where: Path) -> Session:
    """session_from_manifest, its mistakes named by the manifest's key rather than the
    temporary file it rebuilt a profile text in."""
    try:
        return session_from_manifest(data, str(where))
    except ConfigError as exc:
        p = Path(exc.path)
        if p.parent.parent.name.startswith("hil-manifest-") and p.parent.name in data["sources"]:
            key = f"sources.{p.parent.name}" + (f": {exc.key}" if exc.key else "")
            raise ConfigError(where, key, exc.reason) from None
        raise


def run_info(trace: Path, manifest: Path | None = None, overrides: dict | None = None) -> RunInfo:
    """The recorded run's manifest and its session, with ``overrides`` (kind → profile name or
    path, current files) replacing the recorded profiles."""
    where = manifest_path(trace, manifest)
    data = load_manifest(where)
    overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
    unknown = overrides.keys() - OVERRIDABLE.keys()
    if unknown:
        raise ValueError(f"cannot override {sorted(unknown)}")
    rebuilt = dict(data)
    if overrides:
        sources = dict(data.get("sources") or {})
        for kind, name in overrides.items():
            if kind == "mapping":     # a mapping file and the DBC it names
                mapping = load_mapping(name)
                sources["mapping"] = source("mapping", mapping.path)
                sources["dbc"] = source("dbc", mapping.protocol.path)
            else:
                sources[kind] = source(kind, resolve(name, OVERRIDABLE[kind]))
        rebuilt["sources"] = sources
        if "mapping" in overrides:
            overrides["dbc"] = overrides["mapping"]
    session = _session(rebuilt, where)
    return RunInfo(data, where, session, tuple(sorted(overrides)))
