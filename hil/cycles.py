"""Navigation cycles: the shaft-speed reference against time, piecewise linear.

A cycle file (profiles/cycles/*.yaml) lists (time s, speed rpm) points; between points the
reference is interpolated linearly and after the last point it holds. rpm exists only in the
file: :class:`Cycle` holds rad/s.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path

from hil.config import bounds, build, load_yaml, param
from hil.errors import ConfigError
from hil.profiles import resolve
from hil.units import rad_s_to_rpm, rpm_to_rad_s


# A day: the longest a cycle may last. A sil run records 100 rows a second of it, a day being
# some 2 GB of memory already; a longer "cycle" is a mistake (a time in ms, an extra zero).
MAX_CYCLE_S = 86400.0
# The propulsion's rated-speed bound (hil.ship.profile): no shaft reference beyond it.
MAX_CYCLE_RPM = 5000.0


@dataclass(frozen=True)
class CycleFile:
    description: str = param(doc="what the cycle represents and where its shape comes from")
    points: tuple[tuple[float, float], ...] = param(
        items=(bounds(unit="s", ge=0, le=MAX_CYCLE_S),
               bounds(unit="rpm", ge=-MAX_CYCLE_RPM, le=MAX_CYCLE_RPM)),
        doc="(time s, shaft speed rpm), time ascending from 0; a day and 5000 rpm at most")


@dataclass(frozen=True)
class Cycle:
    name: str
    description: str
    times: tuple[float, ...]      # s
    speeds: tuple[float, ...]     # rad/s

    @property
    def duration(self) -> float:
        return self.times[-1]

    @property
    def max_speed(self) -> float:
        return max(abs(w) for w in self.speeds)

    def reference(self, t: float) -> float:
        """Speed reference at time t (rad/s); holds the end values outside the cycle."""
        times, speeds = self.times, self.speeds
        i = bisect.bisect_right(times, t)
        if i == 0:
            return speeds[0]
        if i == len(times):
            return speeds[-1]
        t0, t1 = times[i - 1], times[i]
        w0 = speeds[i - 1]
        return w0 + (speeds[i] - w0) * (t - t0) / (t1 - t0)


def load_cycle(name_or_path: str | Path, max_speed: float | None = None) -> Cycle:
    """Load a cycle by name (profiles/cycles/NAME.yaml) or path; ``max_speed`` (rad/s) bounds it."""
    path = resolve(name_or_path, "cycles")
    f = build(CycleFile, load_yaml(path), path)
    if len(f.points) < 2:
        raise ConfigError(path, "points", "need at least two (time, rpm) points")
    times = tuple(t for t, _ in f.points)
    if times[0] != 0.0:
        raise ConfigError(path, "points[0]", f"the cycle must start at t = 0 s, got {times[0]:g}")
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            raise ConfigError(path, f"points[{i}]", f"time {times[i]:g} s is not after {times[i - 1]:g} s")
    speeds = tuple(rpm_to_rad_s(rpm) for _, rpm in f.points)
    if max_speed is not None:
        for i, w in enumerate(speeds):
            if abs(w) > max_speed * (1 + 1e-9):
                raise ConfigError(path, f"points[{i}]", f"speed {f.points[i][1]:g} rpm exceeds the "
                                                        f"shaft's rated {rad_s_to_rpm(max_speed):.0f} rpm")
    return Cycle(path.stem, f.description, times, speeds)
