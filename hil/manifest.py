"""manifest.json: what a run was (config texts, versions, options, events, tick inputs), enough for
``replay check`` to rebuild the host and say why a recomputed command differs."""

from __future__ import annotations

import platform
import sys
from importlib import metadata

from hil import __version__
from hil.host.inputs import records


def versions() -> dict:
    out = {"hil": __version__, "python": sys.version.split()[0], "platform": platform.platform()}
    for dist in ("python-can", "cantools", "numpy", "scipy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def trace_record(recorder) -> dict | None:
    """What a run wrote to its frames file, for ``manifest(..., trace=...)`` once the recorder
    is closed (None: no recorder); replay check compares a trace with it."""
    if recorder is None:
        return None
    return {"file": recorder.path.name, "frames": recorder.count,
            "bytes": recorder.path.stat().st_size}


def manifest(session, command: str, host, **extra) -> dict:
    """The manifest of a run of ``command`` with ``session``; ``host`` is its HostTick."""
    return {
        "command": command,
        "versions": versions(),
        "rate_hz": 1.0 / session.settings.dt,
        "options": session.options,
        "sources": session.sources,
        "events": host.events,
        "inputs": records(host.inputs),    # what replay gives back to step() at each tick
        "final_mode": host.mode.name,
        "reason": host.reason,
        "failed": host.failed,
        **extra,
    }
