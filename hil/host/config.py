"""The host profile (profiles/host.yaml) and the settings the host tick runs on, derived from
the host, ship and bench profiles so that no number is stated twice."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from enps_drivers.plausibility import Bound, Proportional, Rule, Step
from hil.bench.profile import BenchParams
from hil.config import build, load_yaml, param
from hil.errors import ConfigError
from hil.emulation import EmulationParams, scaling_factor
from hil.host.supervisor import SupervisorParams
from hil.profiles import resolve
from hil.ship.profile import ShipProfile
from hil.units import rpm_to_rad_s

if TYPE_CHECKING:        # the mapping loads the DBC (cantools): only where a host is built
    from enps_drivers.mapping import DriverMapping


@dataclass(frozen=True)
class EmulationFile:
    estimator: Literal["model", "derivative"] = param("model", doc="dω/dt estimator of eq. 39")
    derivative_tau_s: float = param(0.005, unit="s", ge=1e-4, le=1.0,
                                    doc="derivative filter; 0.1 ms-1 s: from under a 5 kHz tick "
                                        "to slower than the shaft")
    tl_rate_max_Nm_s: float = param(200.0, unit="N·m/s", ge=0.1, le=1e5,
                                    doc="TL slew limit; 0.1 N·m/s-100 kN·m/s: a bench's rating in "
                                        "a minute to in a microsecond")


@dataclass(frozen=True)
class SupervisorFile:
    link_timeout_ticks: int = param(3, ge=1, le=1000,
                                    doc="a controller silent this long is lost; 1000: a second at 1 kHz")
    start_timeout_s: float = param(5.0, unit="s", ge=0.01, le=600,
                                   doc="controllers must answer within this; 10 min at most")
    settle_s: float = param(0.0, unit="s", ge=0, le=10,
                            doc="links healthy this long before arming; 10 s proves no more")
    arm_s: float = param(0.05, unit="s", ge=0, le=10,
                         doc="enabled at zero speed before the cycle; 10 s proves no more")
    overspeed_rpm: float = param(1050.0, unit="rpm", ge=1, le=3000,
                                 doc="trip above this; 3000 rpm: twice the bench's speed clamp")
    tl_excess_s: float = param(0.05, unit="s", gt=0, le=10,
                               doc="TL beyond the rating this long trips; 10 s would cook the load")
    ramp_rpm_s: float = param(600.0, unit="rpm/s", ge=1, le=1e5,
                              doc="STOPPING ramp; 1 rpm/s: a stop from 850 rpm in 14 min")
    stopped_rpm: float = param(20.0, unit="rpm", gt=0, le=100,
                               doc="below this the shaft counts as stopped; 100 rpm is not stopped")
    stop_timeout_s: float = param(5.0, unit="s", gt=0, le=600,
                                  doc="STOPPING ends in SAFE after this; 10 min at most")

    def __post_init__(self) -> None:
        if self.settle_s >= self.start_timeout_s:  # the supervisor settles within the timeout
            raise ValueError(f"settle_s {self.settle_s:g} s must be shorter than start_timeout_s "
                             f"{self.start_timeout_s:g} s, within which the links must settle")


@dataclass(frozen=True)
class RecordFile:
    signals_every_ticks: int = param(10, ge=1, le=100_000,
                                     doc="signals.csv decimation; 100 000 ticks: one row a minute or so")
    flush_interval_s: float = param(0.5, unit="s", ge=1e-3, le=1.0,
                                    doc="what a kill -9 can lose; 1 ms-1 s")
    checkpoint_every_s: float = param(60.0, unit="s", ge=0, le=86_400,
                                      doc="a checkpoint of the host's state beside the trace this "
                                          "often (replay check --from, --workers); 0: none; a day "
                                          "at most")


@dataclass(frozen=True)
class ConsoleFile:
    """The operator console's limits (hil.console): its throttle and the live parameters it
    may change while the bench turns, each with its range [low, high]."""
    throttle_max_rpm: float = param(900.0, unit="rpm", gt=0, le=3000,
                                    doc="highest shaft reference the manual throttle may ask "
                                        "(SpeedRef carries ±3000 rpm)")
    throttle_rate_rpm_s: float = param(200.0, unit="rpm/s", gt=0, le=10_000,
                                       doc="how fast the throttle's reference may move")
    sea_margin: tuple[float, float] = param((1.0, 1.5), ge=0.5, le=3.0,
                                            doc="factor on the hull resistance Rt")
    time_scale: tuple[float, float] = param((0.25, 2.0), gt=0, le=10.0,
                                            doc="the cycle's clock against the host's")
    derivative_tau_s: tuple[float, float] = param((0.001, 0.05), unit="s", gt=0, le=1.0,
                                                  doc="filter of the derivative dω/dt estimator")


LIVE_PARAMETERS = ("sea_margin", "time_scale", "derivative_tau_s")


@dataclass(frozen=True)
class ConsoleSettings:
    throttle_max_rpm: float = 900.0
    throttle_step: float = 0.0                 # rad/s per tick
    live: tuple[tuple[str, float, float, str], ...] = ()   # (name, low, high, unit)

    def refuse(self, name: str, value) -> str:
        """Why a live parameter's value is refused ("" if it is taken): the profile's rules
        (a finite number) and the range the profile declares."""
        for n, lo, hi, unit in self.live:
            if n == name:
                if type(value) not in (int, float) or not math.isfinite(value):
                    return f"console.live.{name}: expected a number, got {value!r}"
                if not lo <= value <= hi:
                    return f"console.live.{name}: {value:g} outside [{lo:g}, {hi:g}] {unit}".rstrip()
                return ""
        return f"console.live.{name}: not a live parameter (those: " \
               f"{', '.join(n for n, *_ in self.live)})"


@dataclass(frozen=True)
class HostFile:
    rate_hz: float = param(1000.0, unit="Hz", ge=100.0, le=5000.0,
                           doc="host tick rate; 100 Hz: ten ticks a period of the bench's 8 Hz "
                               "speed loop; 5 kHz: a 0.2 ms tick (hil run also refuses a rate "
                               "whose frames would overload its bus)")
    emulation: EmulationFile = param(EmulationFile())
    supervisor: SupervisorFile = param(SupervisorFile())
    record: RecordFile = param(RecordFile())
    console: ConsoleFile = param(ConsoleFile())
    mapping: str | None = param(None, doc="driver mapping of the bench's protocol (YAML, "
                                          "drivers/mapping.py), relative to this file; "
                                          "default: the bench DBC's own")


@dataclass(frozen=True)
class HostSettings:
    """Everything the host tick needs, SI."""
    dt: float
    emulation: EmulationParams
    supervisor: SupervisorParams
    signals_every: int
    flush_every: int           # ticks between recording flushes
    checkpoint_every: int = 0  # ticks between checkpoints (hil.host.checkpoint; 0: none)
    plausibility: tuple[Rule, ...] = ()   # what the bench can report (bench_plausibility)
    console: ConsoleSettings = ConsoleSettings()
    mapping: DriverMapping | None = None  # the bench's protocol (None: the bench DBC's own)


def load_host_file(path: str | Path | None = None) -> HostFile:
    path = resolve(path or "host", "")
    return build(HostFile, load_yaml(path), path)


def mapping_path(given: str | Path | None, host: Path) -> Path:
    """The driver mapping a host runs with: ``given`` (the command line's), else the host
    profile's ``mapping`` key (relative to that file), else the bench DBC's own."""
    if given is not None:
        return Path(given)
    key = load_host_file(host).mapping
    if key is None:
        from enps_drivers.mapping import BENCH_MAPPING  # cantools loads only when a mapping is used
        return BENCH_MAPPING
    p = host.parent / key
    if not p.is_file():
        raise ConfigError(host, "mapping", f"no such file: {p}")
    return p


def host_settings(h: HostFile, ship: ShipProfile, bench: BenchParams,
                  estimator: str | None = None,
                  mapping: DriverMapping | None = None) -> HostSettings:
    dt = 1.0 / h.rate_hz
    ticks = lambda s: max(1, int(round(s / dt)))  # noqa: E731
    tl_rating = bench.dc_machine.kphi * bench.dc_machine.i_max
    emu = EmulationParams(
        k=scaling_factor(bench.pmsm.p_rated, ship.propulsion.rated_power_W),
        jb=bench.jb, jt=ship.propulsion.Jt, tl_max=tl_rating,
        ft=ship.propulsion.f, fb=bench.fb,
        tl_rate_max=h.emulation.tl_rate_max_Nm_s,
        estimator=estimator or h.emulation.estimator,
        derivative_tau=h.emulation.derivative_tau_s)
    s = h.supervisor
    sup = SupervisorParams(
        overspeed=rpm_to_rad_s(s.overspeed_rpm), tl_rating=tl_rating,
        ramp_rate=rpm_to_rad_s(s.ramp_rpm_s), stopped_speed=rpm_to_rad_s(s.stopped_rpm),
        link_timeout_ticks=s.link_timeout_ticks, start_timeout_ticks=ticks(s.start_timeout_s),
        settle_ticks=ticks(s.settle_s) if s.settle_s > 0 else 0,
        arm_ticks=ticks(s.arm_s) if s.arm_s > 0 else 0, tl_excess_ticks=ticks(s.tl_excess_s),
        stop_timeout_ticks=ticks(s.stop_timeout_s))
    return HostSettings(dt=dt, emulation=emu, supervisor=sup,
                        signals_every=h.record.signals_every_ticks,
                        flush_every=ticks(h.record.flush_interval_s),
                        checkpoint_every=ticks(h.record.checkpoint_every_s)
                        if h.record.checkpoint_every_s > 0 else 0,
                        plausibility=bench_plausibility(bench, dt),
                        console=console_settings(h.console, dt), mapping=mapping)


def console_settings(c: ConsoleFile, dt: float) -> ConsoleSettings:
    units = {f.name: f.metadata["unit"] for f in fields(ConsoleFile)}
    return ConsoleSettings(
        throttle_max_rpm=c.throttle_max_rpm,
        throttle_step=rpm_to_rad_s(c.throttle_rate_rpm_s) * dt,
        live=tuple((n, *getattr(c, n), units[n]) for n in LIVE_PARAMETERS))


# Above this a winding has failed (insulation class H is rated 180 °C): bounds how fast a
# hot winding can cool.
WINDING_TEMP_CEILING_C = 200.0


def bench_plausibility(bench: BenchParams, dt: float) -> tuple[Rule, ...]:
    """What the bench can report, from its physics (enps_drivers.plausibility; the drivers add the
    wire's resolution and one tick of sampling jitter). Each limit is a bound no healthy bench
    reaches, not a typical value: a rule the bench could break would stop a good run."""
    dc, drive, th = bench.dc_machine, bench.drive, bench.thermal
    # the fastest the shaft can change speed: both machines at full torque the same way, and
    # the friction at the top speed too (Jb·dω/dt = T − TL − fb·ω)
    omega_max = rpm_to_rad_s(drive.speed_max_rpm)
    accel = (drive.torque_limit + dc.torque_max + bench.fb * omega_max) / bench.jb
    # the fastest the winding can heat (all five phases at the current limit, peak → rms²
    # halves it) or cool (from the ceiling through the thermal resistance)
    p_cu = 5 * bench.pmsm.rs * drive.i_max ** 2 / 2
    heat = (p_cu + (WINDING_TEMP_CEILING_C - th.t_ambient) / th.r_th) / th.c_th
    return (
        Step("drive.speed", accel * dt),
        Step("drive.winding_temp", heat * dt),
        # the H-bridge limits the current and cannot put out more than its DC bus; the
        # current loop's overshoot stays within 10 % of the limit
        Bound("load.i_a", 1.1 * dc.i_max),
        Bound("load.v_a", dc.udc),
        # a DC machine's torque is kΦ·Ia (braking the shaft for a negative current); 5 % for
        # the flux's drift with magnet temperature
        Proportional("load.torque", "load.i_a", -dc.kphi, 0.05 * dc.torque_max),
    )
