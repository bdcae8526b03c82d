"""A run's signals as named columns, and the files every run directory shares.

``signals.csv`` (one row per recorded sample, columns named with their unit) and
``summary.json`` (peaks and run facts) have the same layout for ``simulate``, ``sil`` and ``run``,
so figures, reports and comparisons read any of them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# The columns every run writes, so any run compares with any other; runs may add more after these.
CORE_COLUMNS = ("t_s", "omega_ref_rpm", "omega_rpm", "torque_ref_Nm", "torque_Nm", "vs_kt",
                "qp_Nm", "tp_N", "rt_N", "pe_W", "pa_W", "J")


@dataclass
class SignalTable:
    """Preallocated columns filled row by row (no per-row allocation)."""

    columns: tuple[str, ...]
    capacity: int
    data: np.ndarray = field(init=False)
    n: int = field(init=False, default=0)

    def __post_init__(self):
        self.data = np.full((self.capacity, len(self.columns)), np.nan)

    def append(self, row) -> None:
        self.data[self.n] = row
        self.n += 1

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[: self.n, self.columns.index(name)]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {c: self[c] for c in self.columns}

    def peaks(self) -> dict[str, float]:
        """Largest magnitude of each signal (time excluded)."""
        out = {}
        for c in self.columns:
            if c != "t_s":
                x = np.abs(self[c])
                out[c] = float(np.nanmax(x)) if x.size and not np.isnan(x).all() else math.nan
        return out

    def write_csv(self, path: Path) -> None:
        np.savetxt(path, self.data[: self.n], delimiter=",", header=",".join(self.columns),
                   comments="", fmt="%.9g")


def run_directory(path: Path) -> Path:
    """Create a run directory (and its parents); a path that cannot be one is a ConfigError."""
    from hil.errors import ConfigError

    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(path, None, f"cannot create the run directory: {exc.strerror or exc}") from None
    return path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Read a signals.csv back as name → column."""
    with open(path, encoding="utf-8") as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=False, default=_jsonable) + "\n",
                    encoding="utf-8")


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
