"""The 5-phase drive: speed PI → optimal / fault-tolerant current references → current control →
5-leg VSI → PMSM, stepped at a fixed sub-rate inside each host tick (paper §III.B, Fig. 7–8).

Control structure
* Speed loop, once per host tick: PI with conditional-integration anti-windup
  (:func:`hil.machines.pi.pi_step`), output clamped to the torque limit. Or a torque reference
  (torque mode) for tests and ripple studies.
* Healthy strategy (no open phase, or open phases but reconfiguration not yet commanded):
  eq. 31 references, which with a first- and third-harmonic back-EMF are constant q-currents in
  the two Park frames (iqm:iqs = 1st:3rd harmonic ratio, id = 0), tracked by one d–q PI per axis
  with back-EMF and cross-coupling feed-forward (eq. 20). Under an open phase these loops keep
  running: the currents cannot follow and the torque ripples (what the paper shows before the
  reconfiguration).
* Fault-tolerant strategy (``ftc_enable`` with at least one open phase): eq. 32 references in
  the natural frame, tracked by one PI per connected phase with a model feed-forward
  e + Rs·iref + [L]_AA·diref/dt. Why this controller: eq. 32 references are not sinusoids (they
  contain every harmonic the projection creates), so a resonant controller would need one
  resonator per harmonic; with the feed-forward the PI only corrects the model error and the
  one-sample discretisation error, it needs no frame and no tuning per fault, and its integrators
  cannot drift (the errors of the connected phases sum to zero).
* Torque limit: healthy, the configured limit; reconfigured, the torque the eq. 32 references give
  with every phase current at the current limit (:func:`torque_capability`).

Gains by pole placement from the machine parameters:
* current PI: zero on the RL pole (ki/kp = Rs/Λ), then the loop is ωc/s and the closed loop first
  order with bandwidth ωc: kp = ωc·Λ, ki = ωc·Rs (Λm, Λs for the two frames; the natural-frame PI
  uses min(Λm, Λs) so no direction exceeds ωc).
* speed PI on Jb·dω/dt = T − f·ω: closed loop s² + 2ζωn·s + ωn² gives kp = 2ζωn·Jb − f,
  ki = ωn²·Jb.

Discretisation (exact for the linear electrical part; computed once)
* Healthy machine: in the Concordia frame the two planes are decoupled RL circuits
  (complex scalars): i⁺ = a·i + b·v − c·e^{jθ}, a = e^{−Rs·h/Λ}, b = (1 − a)/Rs, and c the exact
  response to the back-EMF turning at the speed of the tick.
* With open phases: the connected currents obey di/dt = P·(u − Rs·i − e) with the projector
  P = L⁻¹ − L⁻¹11ᵀL⁻¹/(1ᵀL⁻¹1) (wye constraint), discretised by the matrix exponential of the
  augmented system for every open-phase mask (back-EMF at the substep midpoint).
* The averaged VSI holds the pole voltages over the substep (ZOH). The switching VSI (studies
  only) splits each PWM period into micro-steps and compares the duties with the carrier.
* Within a tick the electrical part sees the tick-mean speed w = ω0 + α·dt/2 (ω0, α given by
  the shaft at the tick start) and the angle θ0 + w·t, which ends the tick where
  θ0 + ω0·dt + α·dt²/2 does; the shaft integrates the exact torque samples and hands the next
  tick its true angle, so the angle error is second order in the change of α over a tick
  (≈ 1e-4 rad after a torque step at dt = 1 ms) and does not accumulate.
* Fast paths (same numbers, tested against the reference path): the healthy tick runs the two
  planes as complex scalars in their Park frames; the reconfigured tick runs the closed loop
  unrolled over the tick (one matrix product, :meth:`DriveModel._lift`) and falls back to the
  substep-by-substep reference path whenever a PI or the VSI reaches its limit.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import Literal

import numpy as np

from hil.config import param
from hil.machines.current_refs import torque_capability
from hil.machines.pi import PIGains, pi_step
from hil.machines.pmsm import PMSMParams, connected, inductance_matrix, plane_inductances
from hil.machines.transforms import DELTA

__all__ = ["DriveControlParams", "ThermalParams", "DriveMode", "DriveState", "DriveTick",
           "DriveModel"]

_SQ = math.sqrt(2.0 / 5.0)
_COS1 = tuple(math.cos(k * DELTA) for k in range(5))
_SIN1 = tuple(math.sin(k * DELTA) for k in range(5))
_COS3 = tuple(math.cos(3 * k * DELTA) for k in range(5))
_SIN3 = tuple(math.sin(3 * k * DELTA) for k in range(5))


@dataclass(frozen=True)
class DriveControlParams:
    """Controller settings and limits of the 5-phase drive."""

    current_bandwidth_hz: float = param(500.0, unit="Hz", ge=1.0, le=5000.0,
                                        doc="current-loop bandwidth; at most half the 10 kHz lowest sub-rate")
    speed_bandwidth_hz: float = param(8.0, unit="Hz", ge=0.1, le=500.0,
                                      doc="speed-loop natural frequency; 500 Hz: a tenth of the "
                                          "fastest current loop")
    speed_damping: float = param(1.0, ge=0.1, le=10.0,
                                 doc="speed-loop damping ratio; 0.1-10: from ringing to sluggish")
    i_max: float = param(6.0, unit="A", ge=0.1, le=1000.0,
                         doc="phase current limit (peak); 0.1-1000 A: drives of 10 W-100 kW")
    torque_limit: float = param(4.2, unit="N·m", ge=0.01, le=1000.0,
                                doc="torque limit, healthy; 1 kN·m: a 100 kW machine at 1000 rpm")
    speed_max_rpm: float = param(1500.0, unit="rpm", ge=10.0, le=30000.0,
                                 doc="speed reference clamp; within the machines' 10-30 000 rpm")
    vsi: Literal["averaged", "switching"] = param("averaged", doc="inverter model")
    pwm_microsteps: int = param(40, ge=2, le=1000,
                               doc="switching model: micro-steps per PWM period; each costs a model step")


@dataclass(frozen=True)
class ThermalParams:
    """First-order winding thermal model C·dϑ/dt = P_cu − (ϑ − ϑamb)/Rth."""

    r_th: float = param(1.5, unit="K/W", ge=1e-3, le=100.0,
                        doc="winding-to-ambient thermal resistance; 1 mK/W-100 K/W: 100 kW to 10 W")
    c_th: float = param(400.0, unit="J/K", ge=1.0, le=1e6,
                        doc="winding + stator heat capacity; 1 J/K-1 MJ/K: 2 g to 2 t of copper and iron")
    t_ambient: float = param(25.0, unit="°C", ge=-40.0, le=60.0,
                             doc="ambient temperature; −40-60 °C: industrial equipment's range")


class DriveMode(IntEnum):
    """The drive controller's state as it reports it."""

    OFF = 0        # gates off, no current
    RUN = 1        # healthy, healthy strategy
    DEGRADED = 2   # open phase(s), healthy strategy still running (ripple)
    FTC = 3        # open phase(s), reconfigured to eq. 32


@dataclass(frozen=True)
class DriveState:
    """Everything the drive carries from one tick to the next."""

    i: tuple[float, float, float, float, float] = (0.0,) * 5   # phase currents a..e, A
    speed_int: float = 0.0                                    # speed PI integrator, N·m
    dq_int: tuple[float, float, float, float] = (0.0,) * 4    # dm, qm, ds, qs PI integrators, V
    nat_int: tuple[float, float, float, float, float] = (0.0,) * 5  # natural-frame PIs, V
    t_ref: float = 0.0                                        # torque reference, N·m
    torque: float = 0.0                                       # torque at the end of the tick
    temp: float = 25.0                                        # winding temperature, °C
    mode: DriveMode = DriveMode.OFF
    energy_in: float = 0.0                                    # drawn from the DC bus, J


@dataclass(frozen=True)
class DriveTick:
    """What a tick produced besides the new state."""

    torque: tuple[float, ...]    # torque at the end of each substep, N·m
    iq_main: float               # measured q-currents (Park frames) at the tick end, A
    iq_sec: float
    p_copper: float              # mean copper loss over the tick, W


class DriveModel:
    """The drive (controller + VSI + machine), compiled once for a substep length ``h``."""

    def __init__(self, machine: PMSMParams, ctrl: DriveControlParams, thermal: ThermalParams,
                 j_bench: float, f_bench: float, h: float, substeps: int):
        self.m, self.ctrl, self.thermal = machine, ctrl, thermal
        self.h, self.n = h, substeps
        m = machine
        _, lm, ls = plane_inductances(m)
        self.lm, self.ls = lm, ls
        p = m.pole_pairs
        self.psi1s = math.sqrt(2.5) * m.psi1       # flux-vector magnitudes in the Concordia planes
        self.psi3s = math.sqrt(2.5) * m.psi3
        norm2 = 2.5 * p * p * (m.psi1 ** 2 + 9.0 * m.psi3 ** 2)   # ‖ε‖², constant when healthy
        self.kq_m = p * self.psi1s / norm2          # iqm_ref / Tref (eq. 31 in the Park frames)
        self.kq_s = 3 * p * self.psi3s / norm2
        # healthy plant: complex-scalar exact discretisation of the two planes
        self.a_m, self.a_s = math.exp(-m.rs * h / lm), math.exp(-m.rs * h / ls)
        self.b_m, self.b_s = (1 - self.a_m) / m.rs, (1 - self.a_s) / m.rs
        # gains (module docstring): voltage limit per axis = the largest undistorted vector
        wc = 2 * math.pi * ctrl.current_bandwidth_hz
        vmax = math.sqrt(2.5) * m.udc / (2 * math.cos(math.pi / 10))
        self.g_m = PIGains(kp=wc * lm, ki=wc * m.rs, limit=vmax)
        self.g_s = PIGains(kp=wc * ls, ki=wc * m.rs, limit=vmax)
        self.g_nat = PIGains(kp=wc * min(lm, ls), ki=wc * m.rs, limit=m.udc)
        wn = 2 * math.pi * ctrl.speed_bandwidth_hz
        kp_w = 2 * ctrl.speed_damping * wn * j_bench - f_bench
        if kp_w <= 0:
            raise ValueError("speed loop: 2ζωn·Jb must exceed f (raise the bandwidth)")
        self.speed_kp, self.speed_ki = kp_w, wn * wn * j_bench
        self.speed_max = ctrl.speed_max_rpm * 2 * math.pi / 60
        # torque limits per open-phase mask (reconfigured): current-limit algebra of eq. 32
        self.t_cap = tuple(min(ctrl.torque_limit, torque_capability(m, ctrl.i_max, mask))
                           for mask in range(32))
        self.t_lim_healthy = min(ctrl.torque_limit, self.t_cap[0])
        self.speed_gains = {lim: PIGains(kp_w, self.speed_ki, lim)
                            for lim in set(self.t_cap) | {self.t_lim_healthy}}
        self.L = inductance_matrix(m)
        self._plants = {mask: self._discretise(mask, h) for mask in range(32)}
        if ctrl.vsi == "switching":
            hm = h / ctrl.pwm_microsteps
            self._micro = {mask: self._discretise(mask, hm) for mask in range(32)}
        self._steps = np.arange(substeps + 1)
        self._lifted = {mask: self._lift(mask) for mask in range(1, 32)}

    # -- precomputation ---------------------------------------------------------------------
    def _discretise(self, mask: int, h: float):
        """(connected indices, Ad, Bd, L_AA rows) of di/dt = P(u − Rs·i − e) over ``h``."""
        con = connected(mask)
        idx = tuple(int(k) for k in np.flatnonzero(con))
        q = len(idx)
        if q < 2:
            return idx, (), (), ()
        laa = self.L[np.ix_(con, con)]
        inv = np.linalg.inv(laa)
        one = np.ones(q)
        proj = inv - np.outer(inv @ one, one @ inv) / (one @ inv @ one)
        aug = np.zeros((2 * q, 2 * q))
        aug[:q, :q] = -self.m.rs * proj * h
        aug[:q, q:] = proj * h
        from scipy.linalg import expm  # only when a drive is built: keeps --help light
        ex = expm(aug)
        tup = lambda a: tuple(tuple(float(v) for v in row) for row in a)   # noqa: E731
        return idx, tup(ex[:q, :q]), tup(ex[:q, q:]), tup(laa)

    # -- public -----------------------------------------------------------------------------
    def reset(self) -> DriveState:
        return DriveState(temp=self.thermal.t_ambient)

    def torque_limit(self, open_mask: int, ftc_active: bool) -> float:
        """Torque limit: configured when healthy, eq. 32 current-limit capability when FTC."""
        return self.t_cap[open_mask & 31] if ftc_active else self.t_lim_healthy

    @staticmethod
    def mode_of(enable: bool, ftc_enable: bool, open_mask: int) -> DriveMode:
        if not enable:
            return DriveMode.OFF
        if open_mask & 31:
            return DriveMode.FTC if ftc_enable else DriveMode.DEGRADED
        return DriveMode.RUN

    def torque_reference(self, x: DriveState, speed_ref: float, mode: DriveMode,
                         open_mask: int, omega0: float,
                         torque_ref: float | None = None) -> tuple[float, float]:
        """The speed loop (once per tick): (Tref, new speed-PI integrator)."""
        t_lim = self.torque_limit(open_mask, mode is DriveMode.FTC)
        if torque_ref is not None:
            return max(-t_lim, min(t_lim, torque_ref)), 0.0
        w_ref = max(-self.speed_max, min(self.speed_max, speed_ref))
        return pi_step(self.speed_gains[t_lim], x.speed_int, w_ref - omega0, self.h * self.n)

    def ideal_iq(self, t_ref: float) -> tuple[float, float]:
        """(iqm, iqs) of eq. 31 in the Park frames for ``t_ref`` (healthy machine)."""
        return t_ref * self.kq_m, t_ref * self.kq_s

    def tick(self, x: DriveState, speed_ref: float, enable: bool, ftc_enable: bool,
             open_mask: int, omega0: float, alpha: float, theta0: float,
             torque_ref: float | None = None,
             reference_path: bool = False) -> tuple[DriveState, DriveTick]:
        """One host tick of ``self.n`` substeps; ω0, α, θ0 (mechanical) from the shaft.

        ``torque_ref`` (N·m) replaces the speed loop (torque mode); ``reference_path`` forces the
        substep-by-substep natural-frame path (for cross-checks of the fast paths).
        """
        open_mask &= 31
        mode = self.mode_of(enable, ftc_enable, open_mask)
        if mode is DriveMode.OFF:
            # Gates off: the currents die through the diodes in a few L/R (~1 ms) — taken as
            # immediate (valid while the back-EMF spread stays below Udc, < ~1250 rpm).
            temp = self.thermal_step(x.temp, 0.0)
            return (replace(self.reset(), temp=temp, energy_in=x.energy_in),
                    DriveTick((0.0,) * self.n, 0.0, 0.0, 0.0))
        ftc = mode is DriveMode.FTC
        t_ref, speed_int = self.torque_reference(x, speed_ref, mode, open_mask, omega0,
                                                 torque_ref)
        dq_int, nat_int = x.dq_int, x.nat_int
        if ftc and x.mode is not DriveMode.FTC:
            nat_int = (0.0,) * 5                   # start the natural-frame PIs from rest
        if not ftc and x.mode is DriveMode.FTC:
            dq_int = (0.0,) * 4
        w = omega0 + 0.5 * alpha * self.n * self.h      # the tick-mean speed (module docstring)
        fast = None
        healthy_fast = open_mask == 0 and self.ctrl.vsi == "averaged" and not reference_path
        if healthy_fast:
            out = self._tick_healthy(x.i, dq_int, t_ref, w, theta0)
            if out is None:
                out = self._tick_healthy(x.i, dq_int, t_ref, w, theta0, fast=False)
            i, dq_int, torques, pcu, e_in = out
        elif ftc and self.ctrl.vsi == "averaged" and not reference_path:
            fast = self._tick_ftc_fast(x.i, nat_int, t_ref, w, theta0, open_mask)
            if fast is not None:
                i, nat_int, torques, pcu, e_in = fast
        if fast is None and not healthy_fast:
            i, dq_int, nat_int, torques, pcu, e_in = self._tick_general(
                x.i, dq_int, nat_int, t_ref, w, theta0, open_mask, ftc)
        iq_m, iq_s = self._iq(i, theta0 + w * self.n * self.h)
        state = DriveState(i=i, speed_int=speed_int, dq_int=dq_int, nat_int=nat_int,
                           t_ref=t_ref, torque=torques[-1], temp=self.thermal_step(x.temp, pcu),
                           mode=mode, energy_in=x.energy_in + e_in)
        return state, DriveTick(torques, iq_m, iq_s, pcu)

    # -- helpers ----------------------------------------------------------------------------
    def thermal_step(self, temp: float, p_cu: float) -> float:
        th = self.thermal
        tau = th.r_th * th.c_th
        target = th.t_ambient + th.r_th * p_cu
        return target + (temp - target) * math.exp(-self.h * self.n / tau)

    def _iq(self, i, theta_mech: float) -> tuple[float, float]:
        th = self.m.pole_pairs * theta_mech
        am = _SQ * sum(c * v for c, v in zip(_COS1, i))
        bm = _SQ * sum(s * v for s, v in zip(_SIN1, i))
        as_ = _SQ * sum(c * v for c, v in zip(_COS3, i))
        bs = _SQ * sum(s * v for s, v in zip(_SIN3, i))
        return (-math.sin(th) * am + math.cos(th) * bm,
                -math.sin(3 * th) * as_ + math.cos(3 * th) * bs)


    def _tick_healthy(self, i0, dq_int, t_ref, w, theta0, fast=True):
        """Healthy machine, averaged VSI, d–q PIs: the two planes as complex scalars in their
        Park frames (speed constant over the tick, so the plant coefficients are per tick).

        ``fast``: the PIs written out in their linear regime (identical to pi_step while no
        limit is reached; the tick returns None at the first limit and the caller redoes it
        with pi_step).
        """
        m, h, n = self.m, self.h, self.n
        p, rs, udc = m.pole_pairs, m.rs, m.udc
        lm, ls, psi1s, psi3s = self.lm, self.ls, self.psi1s, self.psi3s
        g_m, g_s = self.g_m, self.g_s
        we = p * w
        th = p * theta0
        # stationary plant i⁺ = a·i + b·v − c·e^{jθ} seen from frames turning by we·h per step
        rot1 = cmath.exp(-1j * we * h)
        rot3 = cmath.exp(-3j * we * h)
        am, as_ = self.a_m * rot1, self.a_s * rot3
        bm = self.b_m * cmath.exp(-0.5j * we * h)              # voltage held from mid-step angle
        bs = self.b_s * cmath.exp(-1.5j * we * h)
        cm = 1j * we * psi1s * (1 / rot1 - self.a_m) / (rs + 1j * we * lm) * rot1
        cs = 3j * we * psi3s * (1 / rot3 - self.a_s) / (rs + 3j * we * ls) * rot3
        xr, xi = self._alpha_beta(i0)
        r1 = cmath.exp(1j * th)
        r3 = r1 * r1 * r1
        im = complex(xr[0], xr[1]) / r1            # dq of the main plane
        is_ = complex(xi[0], xi[1]) / r3
        # phase-voltage rows in the stationary frame, with the mid-step rotation folded in
        vm_rot = cmath.exp(1j * (th + 0.5 * we * h))
        step1 = cmath.exp(1j * we * h)
        iqm_ref, iqs_ref = t_ref * self.kq_m, t_ref * self.kq_s
        xdm, xqm, xds, xqs = dq_int
        sq = _SQ
        c1, s1, c3, s3 = _COS1, _SIN1, _COS3, _SIN3
        kt1, kt3 = p * psi1s, 3 * p * psi3s
        # rows of phases b, c (d, e mirror them): cos/sin of kδ and 3kδ
        k1c, k1s, k3c, k3s = c1[1], s1[1], c3[1], s3[1]
        k2c, k2s, k4c, k4s = c1[2], s1[2], c3[2], s3[2]
        wl1, wl3, e1, e3 = we * lm, 3 * we * ls, we * psi1s, 3 * we * psi3s
        torques = []
        pcu = e_in = 0.0
        if fast:
            rm, rs_ = complex(0.0, iqm_ref), complex(0.0, iqs_ref)
            kpm, kps, kim, kis = g_m.kp, g_s.kp, g_m.ki * h, g_s.ki * h
            lim_m, lim_s = g_m.limit, g_s.limit
            jwl1, jwl3, je1, je3 = 1j * wl1, 1j * wl3, 1j * e1, 1j * e3
            xm, xs = complex(xdm, xqm), complex(xds, xqs)
        for _ in range(n):
            if fast:
                em, es = rm - im, rs_ - is_
                u0m = jwl1 * im + je1 + kpm * em
                u0s = jwl3 * is_ + je3 + kps * es
                um, us = u0m + xm, u0s + xs
                xm += kim * em
                xs += kis * es
                vm, vs = u0m + xm, u0s + xs
                # |z| < limit bounds both parts: a sufficient test, falls back near the limits
                if (abs(um) >= lim_m or abs(us) >= lim_s or abs(xm) > lim_m or abs(xs) > lim_s
                        or abs(vm) > lim_m or abs(vs) > lim_s):
                    return None
            else:
                idm, iqm, ids, iqs = im.real, im.imag, is_.real, is_.imag
                vdm, xdm = pi_step(g_m, xdm, -idm, h, -wl1 * iqm)
                vqm, xqm = pi_step(g_m, xqm, iqm_ref - iqm, h, wl1 * idm + e1)
                vds, xds = pi_step(g_s, xds, -ids, h, -wl3 * iqs)
                vqs, xqs = pi_step(g_s, xqs, iqs_ref - iqs, h, wl3 * ids + e3)
                vm = complex(vdm, vqm)
                vs = complex(vds, vqs)
            a = vm * vm_rot
            b = vs * (vm_rot * vm_rot * vm_rot)
            ar, ai, br, bi = a.real, a.imag, b.real, b.imag
            v0 = ar + br
            v1 = ar * k1c + ai * k1s + br * k3c + bi * k3s
            v2 = ar * k2c + ai * k2s + br * k4c + bi * k4s
            v3 = ar * k2c - ai * k2s + br * k4c - bi * k4s
            v4 = ar * k1c - ai * k1s + br * k3c - bi * k3s
            hi = max(v0, v1, v2, v3, v4)
            lo = min(v0, v1, v2, v3, v4)
            spread = sq * (hi - lo)
            if spread > udc:                       # VSI: scale the whole vector to the bus
                if fast:
                    return None
                sc = udc / spread
                vm *= sc
                vs *= sc
            im_old, is_old = im, is_
            im = am * im + bm * vm - cm
            is_ = as_ * is_ + bs * vs - cs
            torques.append(kt1 * im.imag + kt3 * is_.imag)
            mm, ms = 0.5 * (im + im_old), 0.5 * (is_ + is_old)
            pcu += mm.real * mm.real + mm.imag * mm.imag + ms.real * ms.real + ms.imag * ms.imag
            e_in += (vm.conjugate() * mm).real + (vs.conjugate() * ms).real
            vm_rot *= step1
        th1 = th + we * h * n
        r1 = cmath.exp(1j * th1)
        a = im * r1
        b = is_ * r1 * r1 * r1
        i = tuple(sq * (a.real * c1[k] + a.imag * s1[k] + b.real * c3[k] + b.imag * s3[k])
                  for k in range(5))
        if fast:
            xdm, xqm, xds, xqs = xm.real, xm.imag, xs.real, xs.imag
        return i, (xdm, xqm, xds, xqs), tuple(torques), rs * pcu / n, e_in * h

    @staticmethod
    def _alpha_beta(i):
        """Concordia (αm, βm), (αs, βs) of a phase vector."""
        return ((_SQ * sum(c * v for c, v in zip(_COS1, i)),
                 _SQ * sum(s * v for s, v in zip(_SIN1, i))),
                (_SQ * sum(c * v for c, v in zip(_COS3, i)),
                 _SQ * sum(s * v for s, v in zip(_SIN3, i))))

    def _eps_rows(self, idx):
        """(4, q) matrix G with ε_A(θ) = [sin θ, cos θ, sin 3θ, cos 3θ] @ G (electrical θ)."""
        m = self.m
        k1, k3 = -m.pole_pairs * m.psi1, -3 * m.pole_pairs * m.psi3
        # εk = −pΨ1·sin(θ − kδ) − 3pΨ3·sin(3θ − 3kδ), the differences expanded
        return np.array([[k1 * _COS1[k] for k in idx], [-k1 * _SIN1[k] for k in idx],
                         [k3 * _COS3[k] for k in idx], [-k3 * _SIN3[k] for k in idx]])

    def _tick_general(self, i0, dq_int, nat_int, t_ref, w, theta0, mask, ftc):
        """Natural-frame machine (any open-phase mask), either controller, either VSI model.

        The reference implementation: every PI through :func:`pi_step`, one substep at a time.
        """
        m, h, n = self.m, self.h, self.n
        p, rs, udc = m.pole_pairs, m.rs, m.udc
        idx, ad, bd, laa = self._plants[mask]
        q = len(idx)
        if q < 2:                                   # fewer than two phases: no current path
            return (0.0,) * 5, dq_int, nat_int, (0.0,) * n, 0.0, 0.0
        switching = self.ctrl.vsi == "switching"
        if switching:
            _, ad_u, bd_u, _ = self._micro[mask]
            mu = self.ctrl.pwm_microsteps
        g = self._eps_rows(idx).tolist()
        c1 = [_COS1[k] for k in idx]
        s1 = [_SIN1[k] for k in idx]
        c3 = [_COS3[k] for k in idx]
        s3 = [_SIN3[k] for k in idx]
        sq = _SQ
        rq = range(q)
        we = p * w

        def eps_at(step):
            th = p * theta0 + we * h * step
            sc = (math.sin(th), math.cos(th), math.sin(3 * th), math.cos(3 * th))
            return th, [sum(sc[r] * g[r][j] for r in range(4)) for j in rq]

        def refs(eps):
            mean = sum(eps) / q
            ep = [e - mean for e in eps]
            nn = sum(e * e for e in ep)
            return [t_ref * e / nn for e in ep]

        cur = [i0[k] for k in idx]
        mean = sum(cur) / q
        # a phase that has just opened: its current is cut and the wye keeps Σi = 0
        cur = [c - mean for c in cur]
        xdm, xqm, xds, xqs = dq_int
        xn = [nat_int[k] for k in idx]
        th, eps0 = eps_at(0)
        r0 = refs(eps0) if ftc else None
        iqm_ref, iqs_ref = t_ref * self.kq_m, t_ref * self.kq_s
        lm, ls, psi1s, psi3s = self.lm, self.ls, self.psi1s, self.psi3s
        torques = []
        pcu = e_in = 0.0
        for step in range(n):
            th1, eps1 = eps_at(step + 1)
            emf = [0.5 * w * (a + b) for a, b in zip(eps0, eps1)]       # midpoint back-EMF
            if ftc:
                r1 = refs(eps1)
                v = []
                for j in rq:
                    row = laa[j]
                    ff = (emf[j] + rs * 0.5 * (r0[j] + r1[j])
                          + sum(row[c] * (r1[c] - r0[c]) for c in rq) / h)
                    out, xn[j] = pi_step(self.g_nat, xn[j], r0[j] - cur[j], h, ff)
                    v.append(out)
                r0 = r1
            else:
                am = sq * sum(c * x for c, x in zip(c1, cur))
                bm = sq * sum(s * x for s, x in zip(s1, cur))
                as_ = sq * sum(c * x for c, x in zip(c3, cur))
                bs = sq * sum(s * x for s, x in zip(s3, cur))
                cs, sn, cs3, sn3 = math.cos(th), math.sin(th), math.cos(3 * th), math.sin(3 * th)
                idm, iqm = cs * am + sn * bm, -sn * am + cs * bm
                ids, iqs = cs3 * as_ + sn3 * bs, -sn3 * as_ + cs3 * bs
                vdm, xdm = pi_step(self.g_m, xdm, -idm, h, -we * lm * iqm)
                vqm, xqm = pi_step(self.g_m, xqm, iqm_ref - iqm, h, we * lm * idm + we * psi1s)
                vds, xds = pi_step(self.g_s, xds, -ids, h, -3 * we * ls * iqs)
                vqs, xqs = pi_step(self.g_s, xqs, iqs_ref - iqs, h,
                                   3 * we * ls * ids + 3 * we * psi3s)
                thm = 0.5 * (th + th1)                 # voltage held from the mid-step angle
                cs, sn, cs3, sn3 = (math.cos(thm), math.sin(thm), math.cos(3 * thm),
                                    math.sin(3 * thm))
                va, vb = cs * vdm - sn * vqm, sn * vdm + cs * vqm
                vas, vbs = cs3 * vds - sn3 * vqs, sn3 * vds + cs3 * vqs
                v = [sq * (va * c1[j] + vb * s1[j] + vas * c3[j] + vbs * s3[j]) for j in rq]
            hi, lo = max(v), min(v)
            if hi - lo > udc:
                sc = udc / (hi - lo)
                v = [x * sc for x in v]
                hi, lo = hi * sc, lo * sc
            old = cur
            if switching:
                # centred duties, pole voltages from the carrier; back-EMF interpolated
                d = [0.5 + (x - 0.5 * (hi + lo)) / udc for x in v]
                for u in range(mu):
                    f = (u + 0.5) / mu
                    car = 1.0 - abs(1.0 - 2.0 * f)
                    inp = [(udc if d[j] > car else 0.0) - w * (eps0[j] + f * (eps1[j] - eps0[j]))
                           for j in rq]
                    cur = [sum(ad_u[j][c] * cur[c] + bd_u[j][c] * inp[c] for c in rq)
                           for j in rq]
            else:
                inp = [v[j] - emf[j] for j in rq]
                cur = [sum(ad[j][c] * cur[c] + bd[j][c] * inp[c] for c in rq) for j in rq]
            torques.append(sum(e * c for e, c in zip(eps1, cur)))
            mid = [0.5 * (a + b) for a, b in zip(cur, old)]
            pcu += rs * sum(x * x for x in mid)
            e_in += sum(a * b for a, b in zip(v, mid))
            eps0, th = eps1, th1
        i = [0.0] * 5
        ni = [0.0] * 5
        for j, k in enumerate(idx):
            i[k] = cur[j]
            ni[k] = xn[j]
        return (tuple(i), (xdm, xqm, xds, xqs), tuple(ni), tuple(torques), pcu / n, e_in * h)

    def _lift(self, mask: int):
        """Closed-loop FTC over one tick, unrolled: (O, H, G', G) with Z = O·z0 + H·refs.

        While no PI output, integrator or VSI limit is reached, pi_step is linear:
        x⁺ = x + ki·h·e, v = ff + (kp + ki·h)·e + x, with ff = e_A + Rs·(r0 + r1)/2 +
        L_AA·(r1 − r0)/h; the back-EMF cancels in the plant input v − e_A, so the state
        z = [i_A, x_A] evolves as z⁺ = Φ·z + G0·r_n + G1·r_(n+1).
        """
        idx, ad, bd, laa = self._plants[mask]
        q = len(idx)
        if q < 2:
            return None
        ad, bd, laa = np.array(ad), np.array(bd), np.array(laa)
        h, n, rs = self.h, self.n, self.m.rs
        kk = self.g_nat.kp + self.g_nat.ki * h
        kih = self.g_nat.ki * h
        eye = np.eye(q)
        phi = np.block([[ad - kk * bd, bd], [-kih * eye, eye]])
        g0 = np.vstack([bd @ ((kk + 0.5 * rs) * eye - laa / h), kih * eye])
        g1 = np.vstack([bd @ (0.5 * rs * eye + laa / h), np.zeros((q, q))])
        o = np.zeros((n * 2 * q, 2 * q))
        hh = np.zeros((n * 2 * q, (n + 1) * q))
        prev_o, prev_h = np.eye(2 * q), np.zeros((2 * q, (n + 1) * q))
        for k in range(n):
            cur_h = phi @ prev_h
            cur_h[:, k * q:(k + 1) * q] += g0
            cur_h[:, (k + 1) * q:(k + 2) * q] += g1
            prev_o = phi @ prev_o
            o[k * 2 * q:(k + 1) * 2 * q] = prev_o
            hh[k * 2 * q:(k + 1) * 2 * q] = cur_h
            prev_h = cur_h
        g = self._eps_rows(idx)
        gp = g - g.mean(axis=1, keepdims=True)            # eq. 32 projection folded in
        return idx, o, hh, gp, g, laa

    def _tick_ftc_fast(self, i0, nat_int, t_ref, w, theta0, mask):
        """The FTC tick through the unrolled loop; None when a limit is reached (fall back)."""
        lift = self._lifted[mask]
        if lift is None:
            return None
        idx, o, hh, gp, g, laa = lift
        q, n, h, rs, p = len(idx), self.n, self.h, self.m.rs, self.m.pole_pairs
        th = p * theta0 + p * w * h * self._steps
        s = np.empty((n + 1, 4))
        s[:, 0] = np.sin(th)
        s[:, 1] = np.cos(th)
        s[:, 2] = np.sin(3 * th)
        s[:, 3] = np.cos(3 * th)
        ep = s @ gp
        eps = s @ g
        r = ep * (t_ref / (ep * ep).sum(axis=1))[:, None]
        cur0 = [i0[k] for k in idx]
        mean = sum(cur0) / q
        z0 = np.array([c - mean for c in cur0] + [nat_int[k] for k in idx])
        z = (o @ z0 + hh @ r.ravel()).reshape(n, 2 * q)
        zp = np.vstack((z0, z[:-1]))
        cur, x, cur_p, x_p = z[:, :q], z[:, q:], zp[:, :q], zp[:, q:]
        e = r[:-1] - cur_p
        ff = (0.5 * w * (eps[:-1] + eps[1:]) + 0.5 * rs * (r[:-1] + r[1:])
              + (r[1:] - r[:-1]) @ laa.T / h)
        gn = self.g_nat
        v = ff + gn.kp * e + x
        lim = gn.limit
        if (np.abs(ff + gn.kp * e + x_p).max() >= lim or np.abs(x).max() > lim
                or np.abs(v).max() > lim or np.ptp(v, axis=1).max() > self.m.udc):
            return None
        torques = (eps[1:] * cur).sum(axis=1)
        mid = 0.5 * (cur + cur_p)
        pcu = rs * float((mid * mid).sum()) / n
        e_in = float((v * mid).sum()) * h
        i = [0.0] * 5
        ni = [0.0] * 5
        last, lastx = z[-1, :q].tolist(), z[-1, q:].tolist()
        for j, k in enumerate(idx):
            i[k] = last[j]
            ni[k] = lastx[j]
        return tuple(i), tuple(ni), tuple(torques.tolist()), pcu, e_in
