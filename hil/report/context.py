"""What a report needs beyond the files: the run's session rebuilt from its manifest (torque
base, fault markers, the full-scale reference), and the samples of the cycle proper."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hil.cycles import Cycle
from hil.errors import HilError
from hil.report.operator import operator_actions
from hil.host.supervisor import Mode
from hil.report.rundir import RunDir

# wirings whose signals come from an emulated bench, so a full-scale reference applies
EMULATED = ("sil", "run", "demo")


@dataclass
class RunContext:
    session: object | None = None              # hil.session.config.Session, when the manifest rebuilds
    notes: list[str] = field(default_factory=list)   # what could not be had, and why
    torque_base: float = float("nan")          # N·m, 1 p.u. of motor torque in the figures
    events: list[tuple[float, str]] = field(default_factory=list)   # (cycle time s, label)
    cols: dict[str, np.ndarray] | None = None  # signals of the cycle proper (RUN rows)


def run_context(run: RunDir) -> RunContext:
    ctx = RunContext()
    if run.manifest is not None:
        try:
            from hil.session.config import session_from_manifest
            ctx.session = session_from_manifest(run.manifest, str(run.path / "manifest.json"))
        except HilError as exc:
            ctx.notes.append(f"the manifest does not rebuild the run's profiles ({exc})")
    if ctx.session is not None:
        ctx.torque_base = ctx.session.plant.rated_torque
        ctx.events = ctx.session.scenario.markers()
    else:
        ctx.torque_base = _default_torque_base(ctx)
    events = run.fact("host_events") or (run.manifest or {}).get("events")
    try:   # the operator's actions (hil.console) beside the scenario's faults
        ctx.events = ctx.events + [(t, text) for _, t, text in
                                   operator_actions(run.manifest, events, run.rate_hz)]
    except HilError as exc:
        ctx.notes.append(f"no operator actions ({exc})")
    ctx.cols = _cycle_rows(run.signals, ctx)
    if ctx.cols is not None and ctx.cols.get("t_s", np.zeros(0)).size:
        end = float(ctx.cols["t_s"].max())   # a run cut short shows only the events it reached
        ctx.events = [(t, label) for t, label in ctx.events if t <= end]
    return ctx


def _default_torque_base(ctx: RunContext) -> float:
    """Without a manifest the ship profile is unknown: the default one gives the p.u. base."""
    try:
        from hil.ship.plant import load_plant
        base = load_plant("ship").rated_torque
    except HilError as exc:
        ctx.notes.append(f"no torque base for p.u. figures ({exc})")
        return float("nan")
    ctx.notes.append("no manifest.json: torque in p.u. of the default ship profile's rated torque")
    return base


def _cycle_rows(cols: dict | None, ctx: RunContext) -> dict | None:
    """Emulated runs log ARMED/STOPPING rows too; the figures show the cycle (RUN) rows."""
    if cols is None or "mode" not in cols:
        return cols
    running = cols["mode"] == Mode.RUN.value
    if not running.any():
        ctx.notes.append("the run never reached RUN: figures show every logged row")
        return cols
    return {k: v[running] for k, v in cols.items()}


def reference(run: RunDir, ctx: RunContext):
    """The full-scale reference of an emulated run (a SignalTable), or None with a note."""
    if run.command not in EMULATED:
        return None
    if ctx.session is None:
        ctx.notes.append("no reference overlay: it needs the run's manifest.json")
        return None
    from hil.compare import reference_run   # the one definition of the reference

    s = ctx.session
    return reference_run(s.plant, _until(s.cycle, s.options.get("duration")), s.settings, s.bench)


def _until(cycle: Cycle, duration: float | None) -> Cycle:
    """The cycle cut at a run's --duration: the reference need not run past the run."""
    if not duration or duration >= cycle.duration:
        return cycle
    keep = [i for i, t in enumerate(cycle.times) if t < duration]
    times = tuple(cycle.times[i] for i in keep) + (duration,)
    speeds = tuple(cycle.speeds[i] for i in keep) + (cycle.reference(duration),)
    return Cycle(cycle.name, cycle.description, times, speeds)
