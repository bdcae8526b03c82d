"""A run's configuration as one object: the profiles it was built from, their texts (so a
manifest can rebuild it bit for bit, on another machine, after the files changed) and the
objects the host tick and the emulator need."""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from enps_drivers.mapping import load_mapping
from hil.bench.profile import BenchParams, load_bench
from hil.cycles import Cycle, load_cycle
from hil.errors import ConfigError
from hil.host.config import HostSettings, host_settings, load_host_file, mapping_path
from hil.ship.plant import ShipPlant
from hil.profiles import resolve
from hil.scenario import NO_FAULTS, Scenario, load_scenario
from hil.ship.profile import load_ship


SOURCE_KINDS = ("ship", "bench", "host", "cycle", "scenario", "mapping", "dbc", "eds")
# the file name a rebuilt source may keep, by its ending
_SUFFIXES = {"dbc": (".dbc",), "eds": (".eds",)}


@dataclass(frozen=True)
class Session:
    settings: HostSettings
    plant: ShipPlant
    bench: BenchParams
    cycle: Cycle
    scenario: Scenario
    sources: dict            # kind → {"path": str, "text": str, "sha256": str}
    options: dict            # estimator, duration, mechanical


def open_session(ship="ship", bench="bench", host="host", cycle="maneuver_120s",
                 scenario: str | None = None, estimator: str | None = None,
                 duration: float | None = None, mechanical: bool = False,
                 mapping: str | Path | None = None) -> Session:
    """Load every profile a run needs (each mistake a one-line ConfigError). ``mapping`` (the
    command line's) wins over the host profile's ``mapping`` key."""
    if duration is not None and not duration > 0:
        raise ConfigError("command line", "--duration", f"expected > 0 s, got {duration:g}")
    paths = {"ship": resolve(ship, ""), "bench": resolve(bench, ""), "host": resolve(host, ""),
             "cycle": resolve(cycle, "cycles")}
    if scenario:
        paths["scenario"] = resolve(scenario, "scenarios")
    paths["mapping"] = mapping_path(mapping, paths["host"])
    m = load_mapping(paths["mapping"])
    paths["dbc"] = m.protocol.path
    if m.cia402 is not None:            # a CiA 402 load: its EDS is an input as well
        paths["eds"] = m.cia402.eds
    return _build(paths, {"estimator": estimator, "duration": duration, "mechanical": mechanical})


def source(kind: str, path: str | Path) -> dict:
    """What a manifest keeps of one input file: its path, its text and the text's sha256 (a
    DBC or an EDS is read byte for byte, as latin-1: they are not always UTF-8)."""
    text = Path(path).read_text(encoding="latin-1" if kind in ("dbc", "eds") else "utf-8")
    return {"path": str(path), "text": text, "sha256": hashlib.sha256(text.encode()).hexdigest()}


def session_from_manifest(manifest: dict, where: str = "manifest.json") -> Session:
    """Rebuild the session a run recorded, from the profile texts kept in its manifest."""
    try:
        sources, options = manifest["sources"], manifest["options"]
        texts = {kind: (str(s["path"]), str(s["text"])) for kind, s in sources.items()}
    except (KeyError, TypeError, AttributeError) as exc:
        raise ConfigError(where, "sources", f"not a run manifest of this program ({exc})") from None
    unknown = set(texts) - set(SOURCE_KINDS)
    if unknown or not {"ship", "bench", "host", "cycle"} <= set(texts) \
            or ("mapping" in texts) != ("dbc" in texts):
        raise ConfigError(where, "sources", f"expected the profiles {', '.join(SOURCE_KINDS)}, "
                                            f"got {', '.join(sorted(map(str, texts)))}")
    with tempfile.TemporaryDirectory(prefix="hil-manifest-") as tmp:
        paths = {}
        for kind, (orig, text) in texts.items():
            # keep the file's own name (a cycle is named by it), but never a path: the manifest
            # decides what is written, not where
            name = Path(orig).name
            suffixes = _SUFFIXES.get(kind, (".yaml", ".yml"))
            if not name.endswith(suffixes) or name.startswith("."):
                name = f"{kind}{suffixes[0]}"
            p = Path(tmp) / kind / name
            p.parent.mkdir()
            p.write_text(text, encoding="latin-1" if kind in ("dbc", "eds") else "utf-8")
            paths[kind] = p
        session = _build(paths, options)
    return replace(session, sources=sources)


def _build(paths: dict, options: dict) -> Session:
    ship = load_ship(paths["ship"])
    bench = load_bench(paths["bench"])
    if options.get("mechanical"):
        bench = replace(bench, electrical=False)
    plant = ShipPlant(ship)
    cycle = load_cycle(paths["cycle"], max_speed=plant.max_speed)
    scen = load_scenario(paths["scenario"], cycle.duration) if "scenario" in paths else NO_FAULTS
    # a run recorded before manifests kept the mapping ran with the bench DBC's own
    mapping = load_mapping(paths["mapping"], paths["dbc"], paths.get("eds")) \
        if "mapping" in paths else None
    settings = host_settings(load_host_file(paths["host"]), ship, bench, options.get("estimator"),
                             mapping)
    sources = {kind: source(kind, p) for kind, p in paths.items()}
    return Session(settings, plant, bench, cycle, scen, sources, dict(options))
