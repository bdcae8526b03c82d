"""The bench profile (profiles/bench.yaml): every part's parameters in one frozen dataclass."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from hil.config import build, load_yaml, param
from hil.machines.dc_machine import DCMachineParams
from hil.machines.drive import DriveControlParams, ThermalParams
from hil.machines.pmsm import PMSMParams
from hil.bench.shaft import ShaftParams

__all__ = ["BenchParams", "load_bench", "default_bench_path"]


@dataclass(frozen=True)
class BenchParams:
    """The software bench: 5-phase PMSM + drive, DC load machine + drive, shaft."""

    pmsm: PMSMParams = field(default_factory=PMSMParams)
    drive: DriveControlParams = field(default_factory=DriveControlParams)
    thermal: ThermalParams = field(default_factory=ThermalParams)
    dc_machine: DCMachineParams = field(default_factory=DCMachineParams)
    shaft: ShaftParams = field(default_factory=ShaftParams)
    min_sub_rate_hz: float = param(10000.0, unit="Hz", ge=10000.0, le=1e6,
                                   doc="electrical sub-rate floor; substeps = ceil(rate·dt). 1 MHz "
                                       "is 1000 substeps a 1 ms tick, far slower than real time")
    electrical: bool = param(True, doc="false: ideal torque loops (mechanical model only)")

    def __post_init__(self) -> None:
        d = self.drive  # the drive's speed-loop gain kp = 2ζωn·Jb − fb must be positive
        if 2 * d.speed_damping * 2 * math.pi * d.speed_bandwidth_hz * self.jb <= self.fb:
            raise ValueError(f"drive: a speed loop of {d.speed_bandwidth_hz:g} Hz, damping "
                             f"{d.speed_damping:g} cannot overcome the bench friction "
                             f"{self.fb:g} N·m·s/rad: raise speed_bandwidth_hz or speed_damping")

    @property
    def jb(self) -> float:
        """Total bench inertia Jb (both rotors + coupling), kg·m²."""
        return self.pmsm.j + self.dc_machine.j + self.shaft.j_coupling

    @property
    def fb(self) -> float:
        """Total viscous friction of the bench, N·m·s/rad."""
        return self.pmsm.f + self.dc_machine.f


def default_bench_path() -> Path:
    from hil.profiles import resolve
    return resolve("bench", "")


def load_bench(path: str | Path | None = None) -> BenchParams:
    """Read a bench profile (default: profiles/bench.yaml); errors name the file and key."""
    path = default_bench_path() if path is None else Path(path)
    return build(BenchParams, load_yaml(path), path)
