"""manifest.json: what a run was (config texts, versions, options, events, tick inputs), enough for
``replay check`` to rebuild the host and say why a recomputed command differs.

It is written twice: before the first tick (``"completed": false``, no outcome yet), so that a
run killed outright still leaves the profiles its frames were computed with, and again at the
end with the outcome (``"completed": true``), the tick inputs replay gives back to step(), and
what the frames file holds (``trace``: file, frames, bytes). Each write replaces the file in one
step.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path

from hil import __version__
from hil.host.inputs import Kind, records
from hil.host.reasons import Reason
from hil.results import write_json

MANIFEST = "manifest.json"


def versions() -> dict:
    out = {"hil": __version__, "python": sys.version.split()[0], "platform": platform.platform()}
    for dist in ("python-can", "cantools", "numpy", "scipy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def started(session, command: str, inject: bool = True, **extra) -> dict:
    """The manifest of a run of ``command`` with ``session`` before its first tick (``inject``:
    the host sends the scenario's BENCH_CTRL frames, as HostTick's argument)."""
    return {
        "command": command,
        "completed": False,
        "started_utc": _utc(),
        "versions": versions(),
        "rate_hz": 1.0 / session.settings.dt,
        "options": {**session.options, "inject": inject},
        "sources": session.sources,
        **extra,
    }


def finished(start: dict, host, **extra) -> dict:
    """``start`` completed with the outcome of the run; ``host`` is its HostTick."""
    return {
        **start,
        "completed": True,
        "ended_utc": _utc(),
        "interrupted": interruption(host),
        "events": host.events,
        "inputs": records(host.inputs),    # what replay gives back to step() at each tick
        "final_mode": host.mode.name,
        "reason": host.reason,
        "failed": host.failed,
        # a CiA 402 load's bring-up (SDO, NMT) before the first tick: not replayed, kept here
        **({"cia402": host.bringup} if getattr(host, "bringup", None) else {}),
        **extra,
    }


def manifest(session, command: str, host, **extra) -> dict:
    """The whole manifest of a finished run of ``command`` with ``session``."""
    return finished(started(session, command), host, **extra)


def interruption(host) -> str | None:
    """The source (SIGINT, SIGTERM) of the first operator stop the host took, if any."""
    return next((i.text for _, i in host.inputs
                 if i.kind is Kind.STOP and i.reason is Reason.OPERATOR_STOP), None)


def trace_record(recorder) -> dict | None:
    """What a run wrote to its frames file, for ``finished(..., trace=...)`` once the recorder
    is closed (None: no recorder); replay check compares a trace with it."""
    if recorder is None:
        return None
    return {"file": recorder.path.name, "frames": recorder.count,
            "bytes": recorder.path.stat().st_size}


def write_manifest(out: Path, data: dict) -> None:
    """Write ``out``/manifest.json in one step: a kill leaves the old one or the new one."""
    tmp = out / f".{MANIFEST}.tmp"
    write_json(tmp, data)
    os.replace(tmp, out / MANIFEST)


def _utc() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
