"""The software bench: 5-phase drive + DC load + shaft, one host tick at a time.

``BenchModel(params, dt_tick)`` compiles the parts for the tick length; ``reset()`` gives the
state at rest; ``step(state, cmd, open_phase_mask)`` advances one tick and returns what the two
bench controllers would report at its end (the DRIVE_FB / DRIVE_FB2 / LOAD_FB content).

Per tick: the drive's speed loop runs once, then the electrical parts run ``substeps`` substeps
(sub-rate = ceil(min_sub_rate·dt)/dt ≥ 10 kHz), each seeing the tick-mean shaft speed predicted
from the torques at the tick start; the shaft then integrates the substep torques exactly
(trapezoidal pairs of the end-of-substep samples, held over each substep). With
``params.electrical = False`` the torque loops are ideal (T = Tref, TL = TL_ref within the limits)
and only the shaft is integrated, for fast runs; open phases keep their effect there: the torque
limit after reconfiguration is the electrical drive's (eq. 32 at the current limit, ripple-free),
and before it the torque ripples as fitted to the electrical drive (:mod:`hil.machines.degraded`).

The electrical tick runs compiled (:mod:`hil.bench.kernel`, numba) where numba is installed; the
code below stays the readable reference and the fallback, held equal to it by tests/bench.

Faults are a separate input (``open_phase_mask``, bit 0 = phase a) so a scenario can inject them;
the drive reports the mask it sees (ideal detection) and whether it has reconfigured
(``ftc_active``: FTC commanded and a phase open).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from hil.bench import kernel
from hil.bench.profile import BenchParams
from hil.bench.shaft import Shaft
from hil.machines.dc_machine import DCLoadModel, LoadMode, LoadState
from hil.machines.degraded import RippleTable, fit_ripple
from hil.machines.drive import DriveModel, DriveMode, DriveState
from hil.machines.pmsm import PMSMParams

def build_frozen(cls, **fields):
    """A frozen dataclass from all its field values, without the generated ``__init__``'s
    ``object.__setattr__`` per field (a third of a compiled tick). Only for the plain state
    and feedback classes used here: no ``__post_init__``, every field given."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


_DRIVE_MODES = tuple(DriveMode)
_REST = DriveState()              # the drive's state fields a mechanical tick leaves at rest
_LOAD_MODES = tuple(LoadMode)

__all__ = ["BenchCommand", "BenchState", "DriveFeedback", "LoadFeedback", "BenchFeedback",
           "BenchModel"]


@dataclass(frozen=True)
class BenchCommand:
    """The host's command for one tick (HOST_CMD content), SI units."""

    speed_ref: float = 0.0            # rad/s, mechanical
    tl_ref: float = 0.0               # N·m, load torque reference (positive brakes)
    drive_enable: bool = False
    load_enable: bool = False
    ftc_enable: bool = False          # allow reconfiguration to eq. 32 when a phase is open
    torque_ref: float | None = None   # N·m: torque mode (bypasses the speed loop) if given


@dataclass(frozen=True)
class BenchState:
    k: int = 0                        # tick index
    omega: float = 0.0                # shaft speed, rad/s
    theta: float = 0.0                # shaft angle, rad (mechanical)
    torque: float = 0.0               # motor torque at the tick end, N·m
    load_torque: float = 0.0          # load torque at the tick end, N·m
    drive: DriveState = field(default_factory=DriveState)
    load: LoadState = field(default_factory=LoadState)


class _PackedState(BenchState):
    """A :class:`BenchState` from the compiled tick: its drive and load records are built from
    the kernel's state vector ``_v`` when first read (a lockstep run steps from it without
    reading them, and building them was a third of the tick's cost around the kernel)."""

    @cached_property
    def drive(self) -> DriveState:
        v, K = self._v, kernel
        return build_frozen(DriveState, i=tuple(v[K.S_I:K.S_SPEED_INT]), speed_int=v[K.S_SPEED_INT],
                            dq_int=tuple(v[K.S_DQ_INT:K.S_NAT_INT]),
                            nat_int=tuple(v[K.S_NAT_INT:K.S_TREF]), t_ref=v[K.S_TREF],
                            torque=v[K.S_DTORQUE], temp=v[K.S_TEMP],
                            mode=_DRIVE_MODES[int(v[K.S_DMODE])], energy_in=v[K.S_EIN])

    @cached_property
    def load(self) -> LoadState:
        v, K = self._v, kernel
        return build_frozen(LoadState, ia=v[K.S_IA], integral=v[K.S_LINT], va=v[K.S_VA],
                            mode=_LOAD_MODES[int(v[K.S_LMODE])], energy_returned=v[K.S_EOUT])


@dataclass(frozen=True)
class DriveFeedback:
    speed: float                      # rad/s
    torque: float                     # N·m
    state: DriveMode
    open_phase_mask: int
    ftc_active: bool
    iq_main: float                    # A (q-current, main Park frame)
    iq_sec: float                     # A (q-current, secondary Park frame)
    udc: float                        # V
    winding_temp: float               # °C


@dataclass(frozen=True)
class LoadFeedback:
    armature_current: float           # A (negative when braking)
    load_torque: float                # N·m (positive brakes)
    armature_voltage: float           # V
    state: LoadMode


@dataclass(frozen=True)
class BenchFeedback:
    drive: DriveFeedback
    load: LoadFeedback


class BenchModel:
    """Drive + DC load + shaft, compiled for the host tick ``dt_tick`` (s)."""

    def __init__(self, params: BenchParams, dt_tick: float, compiled: bool | None = None):
        """``compiled``: run the electrical tick in :mod:`hil.bench.kernel` (default: where
        numba is installed and ``HIL_BENCH_KERNEL`` is not ``reference``); False runs the
        readable reference below, True requires the kernel."""
        if not (dt_tick > 0 and math.isfinite(dt_tick)):
            raise ValueError(f"dt_tick must be a positive time in s, got {dt_tick!r}")
        self.params, self.dt = params, dt_tick
        self.substeps = max(1, math.ceil(params.min_sub_rate_hz * dt_tick - 1e-9))
        self.h = dt_tick / self.substeps
        self.jb, self.fb = params.jb, params.fb
        self.drive = DriveModel(params.pmsm, params.drive, params.thermal, self.jb, self.fb,
                                self.h, self.substeps)
        self.load = DCLoadModel(params.dc_machine, self.h, self.substeps)
        self.shaft = Shaft(self.jb, self.fb, self.h)
        self.tick_shaft = Shaft(self.jb, self.fb, dt_tick)
        if compiled is None:
            compiled = kernel.wanted()
        elif compiled and not kernel.available():
            raise RuntimeError("the compiled bench kernel needs numba (pip install 'enps-hil[fast]')")
        self.compiled = bool(compiled) and params.electrical
        if compiled:
            self._prm = kernel.params(self)
            self._tables = kernel.tables(self.drive)
        self._use_kernel = bool(compiled)
        self._last = None         # the state the last compiled tick returned: its vector is _x
        self._x = np.zeros(kernel.state_size)
        self._ripple: dict[int, RippleTable] = {}    # mechanical mode: fitted per open mask

    @property
    def sub_rate_hz(self) -> float:
        return self.substeps / self.dt

    def reset(self, omega: float = 0.0) -> BenchState:
        """The bench at rest (or spinning freely at ``omega``), both controllers off."""
        return BenchState(omega=omega, drive=self.drive.reset(), load=self.load.reset())

    def warm_up(self) -> None:
        """Compile the electrical kernel now (numba, or load it from its cache), so that a
        process on a bus does not spend its first tick on it (some 20 s with an empty cache);
        the tick stepped here is thrown away."""
        self.step(self.reset(), BenchCommand())

    def step(self, s: BenchState, cmd: BenchCommand, open_phase_mask: int = 0
             ) -> tuple[BenchState, BenchFeedback]:
        """One host tick: the new state and the controllers' feedback at its end."""
        mask = int(open_phase_mask) & 31
        if not self.params.electrical:
            return self._step_mechanical(s, cmd, mask)
        if self.compiled:
            return self._step_compiled(s, cmd, mask)
        alpha = (s.torque - s.load_torque - self.fb * s.omega) / self.jb
        w_mid = s.omega + 0.5 * alpha * self.dt
        dx, dt_out = self.drive.tick(s.drive, cmd.speed_ref, cmd.drive_enable, cmd.ftc_enable,
                                     mask, s.omega, alpha, s.theta, cmd.torque_ref)
        lx, tl = self.load.tick(s.load, cmd.tl_ref, cmd.load_enable, w_mid)
        # net torque held over each substep: mean of its start and end samples
        t_prev, l_prev = s.torque, s.load_torque
        net = []
        for t, l in zip(dt_out.torque, tl):
            net.append(0.5 * (t + t_prev - l - l_prev))
            t_prev, l_prev = t, l
        omega, theta = self.shaft.run(s.omega, s.theta, net)
        state = BenchState(k=s.k + 1, omega=omega, theta=theta, torque=t_prev,
                           load_torque=l_prev, drive=dx, load=lx)
        return state, self._feedback(state, mask, dt_out.iq_main, dt_out.iq_sec)

    def _step_compiled(self, s: BenchState, cmd: BenchCommand, mask: int):
        """The same tick as :meth:`step` through the compiled kernel (state as one vector)."""
        x = self._x
        if s is not self._last:   # not the state the last tick returned: pack it
            d, lo = s.drive, s.load
            x[:kernel.C_SPEED] = (s.omega, s.theta, s.torque, s.load_torque, *d.i, d.speed_int,
                                  *d.dq_int, *d.nat_int, d.t_ref, d.torque, d.temp, d.mode,
                                  d.energy_in, lo.ia, lo.integral, lo.va, lo.mode,
                                  lo.energy_returned, 0.0, 0.0)
        x[kernel.C_SPEED:] = (cmd.speed_ref, cmd.tl_ref, cmd.drive_enable, cmd.load_enable,
                              cmd.ftc_enable,
                              math.nan if cmd.torque_ref is None else cmd.torque_ref, mask)
        kernel.bench_tick(x, self._prm, *self._tables)
        v = x.tolist()
        K = kernel
        state = build_frozen(_PackedState, k=s.k + 1, omega=v[K.S_OMEGA], theta=v[K.S_THETA],
                             torque=v[K.S_TORQUE], load_torque=v[K.S_TL], _v=v)
        self._last = state
        return state, self._report(state, mask, v[K.S_IQM], v[K.S_IQS],
                                   _DRIVE_MODES[int(v[K.S_DMODE])], v[K.S_TEMP], v[K.S_IA],
                                   v[K.S_VA], _LOAD_MODES[int(v[K.S_LMODE])])

    @staticmethod
    def phase_currents(s: BenchState):
        """The five phase currents at the end of ``s`` (A), read from the compiled tick's
        vector when it has one, without building the drive's record (the detector's every tick)."""
        v = s.__dict__.get("_v")
        return s.drive.i if v is None else v[kernel.S_I:kernel.S_SPEED_INT]

    def _step_mechanical(self, s: BenchState, cmd: BenchCommand, mask: int):
        d = self.drive
        mode = d.mode_of(cmd.drive_enable, cmd.ftc_enable, mask)
        if mode is DriveMode.OFF:
            t_ref, speed_int = 0.0, 0.0
        else:
            t_ref, speed_int = d.torque_reference(s.drive, cmd.speed_ref, mode, mask, s.omega,
                                                  cmd.torque_ref)
        dc = self.params.dc_machine
        tl = max(-dc.torque_max, min(dc.torque_max, cmd.tl_ref)) if cmd.load_enable else 0.0
        torque = t_mean = t_ref
        if mode is DriveMode.DEGRADED:            # healthy loops, phase(s) open: the ripple
            c = self.ripple_table(mask).at(s.omega)
            p = self.params.pmsm.pole_pairs
            t_mean = t_ref * RippleTable.mean(c, p * s.theta, p * (s.theta + s.omega * self.dt))
        omega, theta = self.tick_shaft.step(s.omega, s.theta, t_mean - tl)
        if mode is DriveMode.DEGRADED:
            torque = t_ref * RippleTable.shape(c, p * theta)
        iqm, iqs = d.ideal_iq(t_ref)
        pcu = self.params.pmsm.rs * (iqm * iqm + iqs * iqs)       # healthy-current estimate
        # no currents or current-loop integrators in this mode: they stay at rest
        dx = build_frozen(DriveState, i=_REST.i, speed_int=speed_int, dq_int=_REST.dq_int,
                          nat_int=_REST.nat_int, t_ref=t_ref, torque=torque,
                          temp=d.thermal_step(s.drive.temp, pcu), mode=mode,
                          energy_in=s.drive.energy_in)
        ia = -tl / dc.kphi
        va = dc.kphi * 0.5 * (s.omega + omega) + dc.ra * ia
        lx = build_frozen(LoadState, ia=ia, integral=0.0, va=va,
                          mode=LoadMode.RUN if cmd.load_enable else LoadMode.OFF,
                          energy_returned=s.load.energy_returned - va * ia * self.dt)
        state = build_frozen(BenchState, k=s.k + 1, omega=omega, theta=theta, torque=torque,
                             load_torque=tl, drive=dx, load=lx)
        return state, self._feedback(state, mask, iqm, iqs)

    def ripple_table(self, mask: int) -> RippleTable:
        """T/Tref of the healthy strategy with ``mask`` open, fitted to the electrical drive
        at its first use (:mod:`hil.machines.degraded`)."""
        table = self._ripple.get(mask)
        if table is None:
            t_cal = 0.1 * self.drive.t_lim_healthy      # small: no PI or VSI limit is reached
            table = self._ripple[mask] = fit_ripple(
                lambda w: self._degraded_samples(mask, w, t_cal), t_cal,
                self.params.pmsm.omega_rated)
        return table

    def _degraded_samples(self, mask: int, w: float, t_ref: float):
        """(θ electrical, torque) at every substep end of the electrical drive in torque mode,
        healthy loops, ``mask`` open, at the constant speed ``w``: 20 ms to settle, then at
        least one electrical period."""
        d = self.drive
        p, h, n = self.params.pmsm.pole_pairs, d.h, d.n
        dt = h * n
        settle = math.ceil(0.02 / dt)
        ticks = settle + max(10, math.ceil(2 * math.pi / (p * w) / dt))
        thetas, torques = [], []
        if self._use_kernel:
            x = np.zeros(kernel.state_size)
            x[kernel.S_TEMP] = self.params.thermal.t_ambient
            out = np.empty(n)
        else:
            xs = d.reset()
        for k in range(ticks):
            theta0 = w * k * dt
            if self._use_kernel:
                kernel.drive_tick(x, self._prm, 0.0, True, False, mask, w, 0.0, theta0, t_ref,
                                  *self._tables, out)
                tq = out.tolist()
            else:
                xs, o = d.tick(xs, 0.0, True, False, mask, w, 0.0, theta0, torque_ref=t_ref)
                tq = o.torque
            if k >= settle:
                thetas += [p * (theta0 + w * h * (j + 1)) for j in range(n)]
                torques += tq
        return np.array(thetas), np.array(torques)

    def _feedback(self, s: BenchState, mask: int, iqm: float, iqs: float) -> BenchFeedback:
        dx, lx = s.drive, s.load
        return self._report(s, mask, iqm, iqs, dx.mode, dx.temp, lx.ia, lx.va, lx.mode)

    def _report(self, s: BenchState, mask: int, iqm: float, iqs: float, drive_mode: DriveMode,
                temp: float, ia: float, va: float, load_mode: LoadMode) -> BenchFeedback:
        return build_frozen(BenchFeedback, drive=build_frozen(
            DriveFeedback, speed=s.omega, torque=s.torque, state=drive_mode, open_phase_mask=mask,
            ftc_active=drive_mode is DriveMode.FTC, iq_main=iqm, iq_sec=iqs,
            udc=self.params.pmsm.udc, winding_temp=temp), load=build_frozen(
            LoadFeedback, armature_current=ia, load_torque=s.load_torque, armature_voltage=va,
            state=load_mode))

    @property
    def machine(self) -> PMSMParams:
        return self.params.pmsm
