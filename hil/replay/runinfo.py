"""The manifest next to a trace, and the session it rebuilds (with profile overrides)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from hil.errors import ConfigError
from hil.host.inputs import Input, from_records
from hil.manifest import versions
from hil.profiles import resolve
from hil.session import Session, session_from_manifest

OVERRIDABLE = {"ship": "", "bench": "", "host": "", "cycle": "cycles", "scenario": "scenarios"}
# versions whose change can change a recomputed frame (the platform is reported, not blamed)
_VERSION_KEYS = ("hil", "python", "python-can", "cantools", "numpy", "scipy")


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
    return data


def _source(path: Path) -> dict:
    text = path.read_text(encoding="utf-8")
    return {"path": str(path), "text": text, "sha256": hashlib.sha256(text.encode()).hexdigest()}


@dataclass(frozen=True)
class RunInfo:
    manifest: dict
    where: Path
    session: Session
    overridden: tuple[str, ...]          # profile kinds taken from the command line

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

    def config_differences(self) -> list[str]:
        """Profiles the replay uses that are not the recorded ones (hash by hash)."""
        rec = self.manifest.get("sources", {})
        out = []
        for kind, now in self.session.sources.items():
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
                changed = p.is_file() and _source(p)["sha256"] != was.get("sha256")
            except (OSError, UnicodeDecodeError):
                changed = False
            if changed:
                out.append(f"{p} changed since the run (the replay uses the manifest's copy)")
        return out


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
            sources[kind] = _source(resolve(name, OVERRIDABLE[kind]))
        rebuilt["sources"] = sources
    session = session_from_manifest(rebuilt, str(where))
    return RunInfo(data, where, session, tuple(sorted(overrides)))
