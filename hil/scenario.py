"""Fault scenarios: a schedule of what goes wrong on the bench and when.

A scenario file (profiles/scenarios/*.yaml) lists events in time order::

    description: phase 1 opens at 40 s, the drive reconfigures at 50 s
    events:
      - {t: 40.0, open_phases: [1]}         # phases numbered 1-5 (a..e)
      - {t: 50.0, reconfigure: true}         # switch the current references to eq. 32
      - {t: 70.0, comm: drop, target: drive, value: 1, duration: 5}

Phase faults are what the paper studies (§V.B, Figs. 23–28): up to two open phases. A 5-phase
wye machine with three open phases keeps two currents that must be equal and opposite, which
cannot produce a smooth torque at all; the scenario is refused rather than run.
Communication faults (``comm``) are for the emulator's CAN node and take the names of the
bench DBC's BENCH_CTRL CommFault table (drop, delay, corrupt_crc, silent, repeat_counter, ...):
``value`` is the delay in ticks for ``delay`` and "every Nth frame" for the others, ``duration``
the ticks the fault lasts (0: until a ``comm: none`` event).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from hil.config import build, load_yaml, param
from hil.cycles import MAX_CYCLE_S
from hil.errors import ConfigError
from hil.profiles import resolve

PHASES = 5
MAX_OPEN_PHASES = 2


@dataclass(frozen=True)
class Event:
    t: float = param(unit="s", ge=0, le=MAX_CYCLE_S, doc="time from the start of the cycle (a day at most)")
    open_phases: tuple[int, ...] | None = param(None, ge=1, le=PHASES, doc="phases to open (1-5)")
    close_phases: tuple[int, ...] | None = param(None, ge=1, le=PHASES, doc="phases to reconnect")
    reconfigure: bool | None = param(None, doc="true: fault-tolerant references (eq. 32); false: back to healthy")
    comm: str | None = param(None, doc="communication fault: a CommFault name of BENCH_CTRL")
    target: Literal["drive", "load", "both"] = param("both", doc="which controller the comm fault hits")
    value: int = param(1, ge=0, le=65535, doc="CommParam: delay ticks (delay) or every Nth frame (others)")
    duration: int = param(0, ge=0, le=65535, unit="ticks", doc="how long the fault lasts; 0 until cleared")

    def __post_init__(self):
        kinds = [x is not None for x in (self.open_phases, self.close_phases, self.reconfigure, self.comm)]
        if sum(kinds) != 1:
            raise ValueError("each event does exactly one of open_phases, close_phases, "
                             "reconfigure, comm")
        for name in ("open_phases", "close_phases"):
            phases = getattr(self, name)
            if phases is not None and not phases:
                raise ValueError(f"{name} is empty: list the phases (1-{PHASES})")
            if phases is not None and len(set(phases)) != len(phases):
                raise ValueError(f"{name} lists a phase twice: {list(phases)}")
        if self.comm is not None and self.comm not in comm_faults():
            raise ValueError(f"comm: unknown fault {self.comm!r} (known: {', '.join(comm_faults())})")


Reconfiguration = Literal["scheduled", "detected"]


@dataclass(frozen=True)
class ScenarioFile:
    description: str = param(doc="what the scenario tests")
    events: tuple[Event, ...] = param((), doc="events in time order")
    reconfiguration: Reconfiguration = param(
        "scheduled", doc="scheduled: the drive reconfigures at the scenario's reconfigure "
                         "events; detected: it may from the start and does once it detects an "
                         "open phase from its currents (hil.machines.open_phase)")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    events: tuple[Event, ...]
    reconfiguration: Reconfiguration = "scheduled"

    @property
    def detected(self) -> bool:
        """The drive reconfigures on its own detection, not at scheduled events."""
        return self.reconfiguration == "detected"

    def open_mask_at(self, t: float) -> int:
        """Open-phase bit mask (bit 0 = phase 1) in force at time t."""
        mask = 0
        for e in self.events:
            if e.t > t:
                break
            if e.open_phases:
                mask |= _mask(e.open_phases)
            if e.close_phases:
                mask &= ~_mask(e.close_phases)
        return mask

    def reconfigured_at(self, t: float) -> bool:
        on = False
        for e in self.events:
            if e.t > t:
                break
            if e.reconfigure is not None:
                on = e.reconfigure
        return on

    def markers(self) -> list[tuple[float, str]]:
        """(time, label) of each event, for figures."""
        out = []
        for e in self.events:
            if e.open_phases:
                out.append((e.t, "open " + "+".join(map(str, e.open_phases))))
            elif e.close_phases:
                out.append((e.t, "close " + "+".join(map(str, e.close_phases))))
            elif e.reconfigure is not None:
                out.append((e.t, "FTC on" if e.reconfigure else "FTC off"))
            else:
                out.append((e.t, f"{e.comm} {e.target}"))
        return out


NO_FAULTS = Scenario("healthy", "no faults", ())


def comm_faults() -> tuple[str, ...]:
    """The comm-fault names the bench protocol knows (BENCH_CTRL's CommFault value table)."""
    from enps_drivers.dbc import load_protocol

    choices = load_protocol().frame("BENCH_CTRL").signal("CommFault").choices
    return tuple(str(v).lower() for _, v in sorted(choices.items()))


def _mask(phases) -> int:
    m = 0
    for ph in phases:
        m |= 1 << (ph - 1)
    return m


def _phases(phases) -> str:
    return " and ".join(map(str, phases))


def load_scenario(name_or_path: str | Path, duration: float | None = None) -> Scenario:
    """Load and check a scenario; ``duration`` (s) is the cycle's, every event must fall in it."""
    path = resolve(name_or_path, "scenarios")
    f = build(ScenarioFile, load_yaml(path), path)
    mask, last = 0, 0.0
    for i, e in enumerate(f.events):
        key = f"events[{i}]"
        if e.t < last:
            raise ConfigError(path, f"{key}.t", f"{e.t:g} s is before the previous event ({last:g} s)")
        last = e.t
        if duration is not None and e.t > duration:
            raise ConfigError(path, f"{key}.t", f"{e.t:g} s is outside the cycle (0-{duration:g} s)")
        if e.open_phases:
            if already := [p for p in e.open_phases if mask & _mask((p,))]:
                raise ConfigError(path, f"{key}.open_phases", f"phase {_phases(already)} is already "
                                                              "open (opened by an earlier event)")
            mask |= _mask(e.open_phases)
        if e.close_phases:
            if closed := [p for p in e.close_phases if not mask & _mask((p,))]:
                raise ConfigError(path, f"{key}.close_phases", f"phase {_phases(closed)} is not open "
                                                               "(no earlier event opened it)")
            mask &= ~_mask(e.close_phases)
        n_open = bin(mask).count("1")
        if n_open > MAX_OPEN_PHASES:
            raise ConfigError(path, f"{key}.open_phases",
                              f"{n_open} open phases is beyond the drive's fault tolerance (at most "
                              f"{MAX_OPEN_PHASES}): with 3 of 5 phases open the 2 remaining currents "
                              "must cancel and no smooth torque is possible")
    if f.reconfiguration == "detected" and any(e.reconfigure is not None for e in f.events):
        i = next(i for i, e in enumerate(f.events) if e.reconfigure is not None)
        raise ConfigError(path, f"events[{i}].reconfigure", "a scenario with reconfiguration: "
                                                            "detected schedules no reconfiguration")
    return Scenario(path.stem, f.description, f.events, f.reconfiguration)
