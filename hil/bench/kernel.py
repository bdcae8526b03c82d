"""The bench's electrical tick compiled with numba: the same physics as the readable model.

:class:`hil.bench.model.BenchModel` keeps the readable reference (the dataclass parts of
:mod:`hil.machines` and :mod:`hil.bench.shaft`); this module is its one-to-one transcription into
functions of plain floats and arrays, compiled once (``cache=True``: later processes load the
machine code from ``__pycache__``). The correspondence, function by function:

* :func:`pi_step`            — :func:`hil.machines.pi.pi_step`
* :func:`drive_healthy`      — ``DriveModel._tick_healthy`` (healthy machine, averaged VSI: the
  two planes as complex scalars, its linear-regime variant and the limited one)
* :func:`drive_substeps`     — ``DriveModel._tick_general`` (natural frame, any open-phase mask,
  either controller, averaged or switching VSI); the reference's unrolled FTC tick
  (``_tick_ftc_fast``) is the same arithmetic regrouped and is not transcribed
* :func:`drive_tick`         — ``DriveModel.tick`` with ``mode_of``, ``torque_reference``,
  ``thermal_step`` and ``_iq``
* :func:`load_tick`          — ``DCLoadModel.tick``
* :func:`bench_tick`         — ``BenchModel.step`` (electrical), with ``Shaft.run``

The state travels as one float vector (layout ``S_*`` below), the parameters as one float vector
(``P_*``) and the per-mask plant tables as arrays built by :func:`tables`. Without numba the
kernel is not used (``available()`` is False) and the model runs its reference path;
``HIL_BENCH_KERNEL=reference`` forces that path where numba is installed.
"""

from __future__ import annotations

import cmath
import math
import os

import numpy as np

from hil.machines.transforms import DELTA

try:
    from numba import njit
except ImportError:                               # the optional extra 'fast' is not installed
    njit = None

__all__ = ["available", "wanted", "params", "tables", "bench_tick", "drive_tick", "state_size"]

# -- state vector ---------------------------------------------------------------------------
S_OMEGA, S_THETA, S_TORQUE, S_TL = 0, 1, 2, 3
S_I = 4                                            # 5 phase currents
S_SPEED_INT = 9
S_DQ_INT = 10                                      # 4 d–q integrators
S_NAT_INT = 14                                     # 5 natural-frame integrators
S_TREF, S_DTORQUE, S_TEMP, S_DMODE, S_EIN = 19, 20, 21, 22, 23
S_IA, S_LINT, S_VA, S_LMODE, S_EOUT = 24, 25, 26, 27, 28
S_IQM, S_IQS = 29, 30                              # outputs: q-currents at the tick end
# the tick's command (inputs): BenchCommand fields, torque_ref NaN in speed mode, the mask
C_SPEED, C_TL, C_DRIVE, C_LOAD, C_FTC, C_TORQUE, C_MASK = range(31, 38)
state_size = 38

# -- parameter vector -----------------------------------------------------------------------
(P_H, P_N, P_DT, P_JB, P_FB, P_P, P_RS, P_UDC, P_PSI1, P_PSI3, P_LM, P_LS, P_PSI1S, P_PSI3S,
 P_KQM, P_KQS, P_GM_KP, P_GM_KI, P_GM_LIM, P_GS_KP, P_GS_KI, P_GS_LIM, P_GN_KP, P_GN_KI,
 P_GN_LIM, P_SPEED_KP, P_SPEED_KI, P_SPEED_MAX, P_TLIM_HEALTHY, P_TH_RTH, P_TH_CTH, P_TH_AMB,
 P_SWITCHING, P_MU, P_DC_A, P_DC_B, P_DC_KP, P_DC_KI, P_DC_LIM, P_DC_IMAX, P_DC_KPHI,
 P_SH_A, P_SH_B, P_SH_C, P_SH_D, P_DTICK, P_AM, P_AS, P_BM, P_BS) = range(50)
P_TCAP = 50                                        # 32 torque limits (reconfigured), per mask
# cos kδ, sin kδ, cos 3kδ, sin 3kδ of the five phases k (rows of 5): constants of every tick,
# worked out once
P_TRIG = P_TCAP + 32
param_size = P_TRIG + 20

OFF, RUN, DEGRADED, FTC = 0, 1, 2, 3               # hil.machines.drive.DriveMode


def wanted() -> bool:
    """The compiled kernel is installed and not refused by ``HIL_BENCH_KERNEL=reference``."""
    return available() and os.environ.get("HIL_BENCH_KERNEL", "") != "reference"


def available() -> bool:
    return njit is not None


def params(model) -> np.ndarray:
    """The parameter vector of a :class:`~hil.bench.model.BenchModel`."""
    d, ld, sh = model.drive, model.load, model.shaft
    m, th, dc = d.m, d.thermal, ld.p
    v = np.zeros(param_size)
    v[:P_TCAP] = (
        d.h, d.n, d.h * d.n, model.jb, model.fb, m.pole_pairs, m.rs, m.udc, m.psi1, m.psi3,
        d.lm, d.ls, d.psi1s, d.psi3s, d.kq_m, d.kq_s, d.g_m.kp, d.g_m.ki, d.g_m.limit,
        d.g_s.kp, d.g_s.ki, d.g_s.limit, d.g_nat.kp, d.g_nat.ki, d.g_nat.limit,
        d.speed_kp, d.speed_ki, d.speed_max, d.t_lim_healthy, th.r_th, th.c_th, th.t_ambient,
        1.0 if d.ctrl.vsi == "switching" else 0.0, d.ctrl.pwm_microsteps,
        ld.a, ld.b, ld.gains.kp, ld.gains.ki, ld.gains.limit, dc.i_max, dc.kphi,
        sh.a, sh.b, sh.c, sh.d, model.dt, d.a_m, d.a_s, d.b_m, d.b_s)
    v[P_TCAP:P_TRIG] = d.t_cap
    v[P_TRIG:] = [f(n * k * DELTA) for n, f in ((1, math.cos), (1, math.sin), (3, math.cos),
                                                (3, math.sin)) for k in range(5)]
    return v


def tables(drive) -> tuple[np.ndarray, np.ndarray]:
    """Per-mask plant tables of a DriveModel (``DriveModel._plants`` and ``_micro``):

    * ``itab[mask]``: the connected phases' indices (5 slots) then their count q;
    * ``ftab[T_*, mask]``: Ad, Bd, L_AA (q × q, top-left of 5 × 5) and the switching model's
      micro-step Ad, Bd.
    """
    itab = np.zeros((32, 6), dtype=np.int64)
    ftab = np.zeros((5, 32, 5, 5))
    micro = getattr(drive, "_micro", None)
    for mask in range(32):
        con, a, b, l = drive._plants[mask]
        n = len(con)
        itab[mask, :n] = con
        itab[mask, 5] = n
        if n >= 2:
            ftab[T_AD, mask, :n, :n], ftab[T_BD, mask, :n, :n] = a, b
            ftab[T_LAA, mask, :n, :n] = l
            if micro is not None:
                ftab[T_ADU, mask, :n, :n] = micro[mask][1]
                ftab[T_BDU, mask, :n, :n] = micro[mask][2]
    return itab, ftab


T_AD, T_BD, T_LAA, T_ADU, T_BDU = range(5)


def _pi_step(kp, ki, limit, integral, error, dt, ff):
    unsat = ff + kp * error + integral
    if abs(unsat) < limit or unsat * error < 0.0:
        integral = integral + ki * error * dt
        integral = max(-limit, min(limit, integral))
        unsat = ff + kp * error + integral
    return max(-limit, min(limit, unsat)), integral


def _thermal_step(prm, temp, p_cu):
    tau = prm[P_TH_RTH] * prm[P_TH_CTH]
    target = prm[P_TH_AMB] + prm[P_TH_RTH] * p_cu
    return target + (temp - target) * math.exp(-prm[P_H] * prm[P_N] / tau)


def _drive_healthy(x, prm, t_ref, w, theta0, fast, torques):
    """``DriveModel._tick_healthy``: the two planes as complex scalars in their Park frames.

    Writes the currents and d–q integrators into ``x`` and returns (True, p_copper, energy);
    with ``fast`` (PIs in their linear regime) returns (False, 0, 0) at the first limit and
    leaves ``x`` untouched, as the reference returns None.
    """
    n = int(prm[P_N])
    h, p, rs, udc = prm[P_H], prm[P_P], prm[P_RS], prm[P_UDC]
    lm, ls, psi1s, psi3s = prm[P_LM], prm[P_LS], prm[P_PSI1S], prm[P_PSI3S]
    a_m, a_s, b_m, b_s = prm[P_AM], prm[P_AS], prm[P_BM], prm[P_BS]
    sq = math.sqrt(2.0 / 5.0)
    c1, s1 = prm[P_TRIG:P_TRIG + 5], prm[P_TRIG + 5:P_TRIG + 10]
    c3, s3 = prm[P_TRIG + 10:P_TRIG + 15], prm[P_TRIG + 15:P_TRIG + 20]
    we = p * w
    th = p * theta0
    rot1 = cmath.exp(-1j * we * h)
    rot3 = cmath.exp(-3j * we * h)
    am, as_ = a_m * rot1, a_s * rot3
    bm = b_m * cmath.exp(-0.5j * we * h)
    bs = b_s * cmath.exp(-1.5j * we * h)
    cm = 1j * we * psi1s * (1 / rot1 - a_m) / (rs + 1j * we * lm) * rot1
    cs = 3j * we * psi3s * (1 / rot3 - a_s) / (rs + 3j * we * ls) * rot3
    xr0 = xr1 = xi0 = xi1 = 0.0
    for k in range(5):
        ik = x[S_I + k]
        xr0 += c1[k] * ik
        xr1 += s1[k] * ik
        xi0 += c3[k] * ik
        xi1 += s3[k] * ik
    r1 = cmath.exp(1j * th)
    r3 = r1 * r1 * r1
    im = complex(sq * xr0, sq * xr1) / r1
    is_ = complex(sq * xi0, sq * xi1) / r3
    vm_rot = cmath.exp(1j * (th + 0.5 * we * h))
    step1 = cmath.exp(1j * we * h)
    iqm_ref, iqs_ref = t_ref * prm[P_KQM], t_ref * prm[P_KQS]
    xdm, xqm, xds, xqs = x[S_DQ_INT], x[S_DQ_INT + 1], x[S_DQ_INT + 2], x[S_DQ_INT + 3]
    kt1, kt3 = p * psi1s, 3 * p * psi3s
    k1c, k1s, k3c, k3s = c1[1], s1[1], c3[1], s3[1]
    k2c, k2s, k4c, k4s = c1[2], s1[2], c3[2], s3[2]
    wl1, wl3, e1, e3 = we * lm, 3 * we * ls, we * psi1s, 3 * we * psi3s
    gm_kp, gm_ki, lim_m = prm[P_GM_KP], prm[P_GM_KI], prm[P_GM_LIM]
    gs_kp, gs_ki, lim_s = prm[P_GS_KP], prm[P_GS_KI], prm[P_GS_LIM]
    rm, rs_ = complex(0.0, iqm_ref), complex(0.0, iqs_ref)
    kim, kis = gm_ki * h, gs_ki * h
    jwl1, jwl3, je1, je3 = 1j * wl1, 1j * wl3, 1j * e1, 1j * e3
    xm, xs = complex(xdm, xqm), complex(xds, xqs)
    pcu = e_in = 0.0
    for step in range(n):
        if fast:
            em, es = rm - im, rs_ - is_
            u0m = jwl1 * im + je1 + gm_kp * em
            u0s = jwl3 * is_ + je3 + gs_kp * es
            um, us = u0m + xm, u0s + xs
            xm += kim * em
            xs += kis * es
            vm, vs = u0m + xm, u0s + xs
            if (abs(um) >= lim_m or abs(us) >= lim_s or abs(xm) > lim_m or abs(xs) > lim_s
                    or abs(vm) > lim_m or abs(vs) > lim_s):
                return False, 0.0, 0.0
        else:
            idm, iqm, ids, iqs = im.real, im.imag, is_.real, is_.imag
            vdm, xdm = _pi_step(gm_kp, gm_ki, lim_m, xdm, -idm, h, -wl1 * iqm)
            vqm, xqm = _pi_step(gm_kp, gm_ki, lim_m, xqm, iqm_ref - iqm, h, wl1 * idm + e1)
            vds, xds = _pi_step(gs_kp, gs_ki, lim_s, xds, -ids, h, -wl3 * iqs)
            vqs, xqs = _pi_step(gs_kp, gs_ki, lim_s, xqs, iqs_ref - iqs, h, wl3 * ids + e3)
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
        if spread > udc:
            if fast:
                return False, 0.0, 0.0
            sc = udc / spread
            vm *= sc
            vs *= sc
        im_old, is_old = im, is_
        im = am * im + bm * vm - cm
        is_ = as_ * is_ + bs * vs - cs
        torques[step] = kt1 * im.imag + kt3 * is_.imag
        mm, ms = 0.5 * (im + im_old), 0.5 * (is_ + is_old)
        pcu += mm.real * mm.real + mm.imag * mm.imag + ms.real * ms.real + ms.imag * ms.imag
        e_in += (vm.conjugate() * mm).real + (vs.conjugate() * ms).real
        vm_rot *= step1
    th1 = th + we * h * n
    r1 = cmath.exp(1j * th1)
    a = im * r1
    b = is_ * r1 * r1 * r1
    for k in range(5):
        x[S_I + k] = sq * (a.real * c1[k] + a.imag * s1[k] + b.real * c3[k] + b.imag * s3[k])
    if fast:
        xdm, xqm, xds, xqs = xm.real, xm.imag, xs.real, xs.imag
    x[S_DQ_INT], x[S_DQ_INT + 1], x[S_DQ_INT + 2], x[S_DQ_INT + 3] = xdm, xqm, xds, xqs
    return True, rs * pcu / n, e_in * h


def _drive_substeps(x, prm, mask, ftc, t_ref, w, theta0, idx5, q, ad, bd, laa, adu, bdu,
                    torques):
    """``DriveModel._tick_general`` on the state vector ``x`` (currents and integrators in
    place); fills ``torques`` (one per substep); returns (p_copper, energy drawn)."""
    n = int(prm[P_N])
    h, p, rs, udc = prm[P_H], prm[P_P], prm[P_RS], prm[P_UDC]
    if q < 2:
        for k in range(5):
            x[S_I + k] = 0.0
        for k in range(n):
            torques[k] = 0.0
        return 0.0, 0.0
    sq = math.sqrt(2.0 / 5.0)
    k1, k3 = -p * prm[P_PSI1], -3 * p * prm[P_PSI3]
    # every per-phase vector of the tick in one allocation: rows of one scratch array
    work = np.empty((19, q))
    g = work[0:4]
    c1, s1, c3, s3 = work[4], work[5], work[6], work[7]
    for j in range(q):
        k = idx5[j]
        c1[j], s1[j] = prm[P_TRIG + k], prm[P_TRIG + 5 + k]
        c3[j], s3[j] = prm[P_TRIG + 10 + k], prm[P_TRIG + 15 + k]
        g[0, j], g[1, j], g[2, j], g[3, j] = k1 * c1[j], -k1 * s1[j], k3 * c3[j], -k3 * s3[j]
    we = p * w
    cur = work[8]
    mean = 0.0
    for j in range(q):
        cur[j] = x[S_I + idx5[j]]
        mean += cur[j]
    mean = mean / q
    for j in range(q):
        cur[j] = cur[j] - mean
    xdm, xqm, xds, xqs = x[S_DQ_INT], x[S_DQ_INT + 1], x[S_DQ_INT + 2], x[S_DQ_INT + 3]
    xn = work[9]
    for j in range(q):
        xn[j] = x[S_NAT_INT + idx5[j]]
    eps0, eps1, r0, r1 = work[10], work[11], work[12], work[13]
    th = _eps_at(p * theta0, g, q, eps0)
    if ftc:
        _refs(t_ref, eps0, q, r0)
    iqm_ref, iqs_ref = t_ref * prm[P_KQM], t_ref * prm[P_KQS]
    lm, ls, psi1s, psi3s = prm[P_LM], prm[P_LS], prm[P_PSI1S], prm[P_PSI3S]
    gm_kp, gm_ki, gm_lim = prm[P_GM_KP], prm[P_GM_KI], prm[P_GM_LIM]
    gs_kp, gs_ki, gs_lim = prm[P_GS_KP], prm[P_GS_KI], prm[P_GS_LIM]
    gn_kp, gn_ki, gn_lim = prm[P_GN_KP], prm[P_GN_KI], prm[P_GN_LIM]
    switching = prm[P_SWITCHING] != 0.0
    mu = int(prm[P_MU])
    v, emf, inp, old, d = work[14], work[15], work[16], work[17], work[18]
    pcu = e_in = 0.0
    for step in range(n):
        th1 = _eps_at(p * theta0 + we * h * (step + 1), g, q, eps1)
        for j in range(q):
            emf[j] = 0.5 * w * (eps0[j] + eps1[j])
        if ftc:
            _refs(t_ref, eps1, q, r1)
            for j in range(q):
                acc = 0.0
                for c in range(q):
                    acc += laa[j, c] * (r1[c] - r0[c])
                ff = emf[j] + rs * 0.5 * (r0[j] + r1[j]) + acc / h
                v[j], xn[j] = _pi_step(gn_kp, gn_ki, gn_lim, xn[j], r0[j] - cur[j], h, ff)
            for j in range(q):
                r0[j] = r1[j]
        else:
            am = bm = as_ = bs = 0.0
            for j in range(q):
                am += c1[j] * cur[j]
                bm += s1[j] * cur[j]
                as_ += c3[j] * cur[j]
                bs += s3[j] * cur[j]
            am, bm, as_, bs = sq * am, sq * bm, sq * as_, sq * bs
            cs, sn, cs3, sn3 = math.cos(th), math.sin(th), math.cos(3 * th), math.sin(3 * th)
            idm, iqm = cs * am + sn * bm, -sn * am + cs * bm
            ids, iqs = cs3 * as_ + sn3 * bs, -sn3 * as_ + cs3 * bs
            vdm, xdm = _pi_step(gm_kp, gm_ki, gm_lim, xdm, -idm, h, -we * lm * iqm)
            vqm, xqm = _pi_step(gm_kp, gm_ki, gm_lim, xqm, iqm_ref - iqm, h,
                                we * lm * idm + we * psi1s)
            vds, xds = _pi_step(gs_kp, gs_ki, gs_lim, xds, -ids, h, -3 * we * ls * iqs)
            vqs, xqs = _pi_step(gs_kp, gs_ki, gs_lim, xqs, iqs_ref - iqs, h,
                                3 * we * ls * ids + 3 * we * psi3s)
            thm = 0.5 * (th + th1)
            cs, sn, cs3, sn3 = (math.cos(thm), math.sin(thm), math.cos(3 * thm),
                                math.sin(3 * thm))
            va, vb = cs * vdm - sn * vqm, sn * vdm + cs * vqm
            vas, vbs = cs3 * vds - sn3 * vqs, sn3 * vds + cs3 * vqs
            for j in range(q):
                v[j] = sq * (va * c1[j] + vb * s1[j] + vas * c3[j] + vbs * s3[j])
        hi, lo = v[0], v[0]
        for j in range(1, q):
            hi, lo = max(hi, v[j]), min(lo, v[j])
        if hi - lo > udc:
            sc = udc / (hi - lo)
            for j in range(q):
                v[j] = v[j] * sc
            hi, lo = hi * sc, lo * sc
        for j in range(q):
            old[j] = cur[j]
        if switching:
            for j in range(q):
                d[j] = 0.5 + (v[j] - 0.5 * (hi + lo)) / udc
            for u in range(mu):
                f = (u + 0.5) / mu
                car = 1.0 - abs(1.0 - 2.0 * f)
                for j in range(q):
                    inp[j] = ((udc if d[j] > car else 0.0)
                              - w * (eps0[j] + f * (eps1[j] - eps0[j])))
                _matvec2(adu, bdu, cur, inp, q, emf)     # emf reused as scratch
                for j in range(q):
                    cur[j] = emf[j]
        else:
            for j in range(q):
                inp[j] = v[j] - emf[j]
            _matvec2(ad, bd, cur, inp, q, emf)
            for j in range(q):
                cur[j] = emf[j]
        t = 0.0
        for j in range(q):
            t += eps1[j] * cur[j]
        torques[step] = t
        s2 = 0.0
        ev = 0.0
        for j in range(q):
            mid = 0.5 * (cur[j] + old[j])
            s2 += mid * mid
            ev += v[j] * mid
        pcu += rs * s2
        e_in += ev
        for j in range(q):
            eps0[j] = eps1[j]
        th = th1
    for k in range(5):
        x[S_I + k] = 0.0
        x[S_NAT_INT + k] = 0.0
    for j in range(q):
        x[S_I + idx5[j]] = cur[j]
        x[S_NAT_INT + idx5[j]] = xn[j]
    x[S_DQ_INT], x[S_DQ_INT + 1], x[S_DQ_INT + 2], x[S_DQ_INT + 3] = xdm, xqm, xds, xqs
    return pcu / n, e_in * h


def _eps_at(th, g, q, out):
    """ε of the connected phases at electrical angle ``th`` (``_tick_general.eps_at``)."""
    s0, s1, s2, s3 = math.sin(th), math.cos(th), math.sin(3 * th), math.cos(3 * th)
    for j in range(q):
        out[j] = 0.0 + s0 * g[0, j] + s1 * g[1, j] + s2 * g[2, j] + s3 * g[3, j]
    return th


def _refs(t_ref, eps, q, out):
    """Eq. 31/32 references of the connected phases (``_tick_general.refs``)."""
    mean = 0.0
    for j in range(q):
        mean += eps[j]
    mean = mean / q
    nn = 0.0
    for j in range(q):
        out[j] = eps[j] - mean
        nn += out[j] * out[j]
    for j in range(q):
        out[j] = t_ref * out[j] / nn


def _matvec2(a, b, x, u, q, out):
    """out = a·x + b·u, summed in the reference's order (a[j,0]x0 + b[j,0]u0 + a[j,1]x1 …)."""
    for j in range(q):
        acc = 0.0
        for c in range(q):
            acc += a[j, c] * x[c] + b[j, c] * u[c]
        out[j] = acc


def _drive_tick(x, prm, speed_ref, enable, ftc_enable, mask, omega0, alpha, theta0, torque_ref,
                itab, ftab, torques):
    """``DriveModel.tick`` on the state vector; ``torque_ref`` NaN = speed mode."""
    n = int(prm[P_N])
    if not enable:
        mode = OFF
    elif mask != 0:
        mode = FTC if ftc_enable else DEGRADED
    else:
        mode = RUN
    if mode == OFF:
        temp = _thermal_step(prm, x[S_TEMP], 0.0)
        for k in range(S_I, S_DMODE + 1):
            x[k] = 0.0
        x[S_TEMP] = temp
        for k in range(n):
            torques[k] = 0.0
        x[S_IQM] = x[S_IQS] = 0.0
        return
    ftc = mode == FTC
    t_lim = prm[P_TCAP + mask] if ftc else prm[P_TLIM_HEALTHY]
    if not math.isnan(torque_ref):
        t_ref, speed_int = max(-t_lim, min(t_lim, torque_ref)), 0.0
    else:
        w_ref = max(-prm[P_SPEED_MAX], min(prm[P_SPEED_MAX], speed_ref))
        t_ref, speed_int = _pi_step(prm[P_SPEED_KP], prm[P_SPEED_KI], t_lim, x[S_SPEED_INT],
                                    w_ref - omega0, prm[P_DT], 0.0)
    prev = int(x[S_DMODE])
    if ftc and prev != FTC:
        for k in range(5):
            x[S_NAT_INT + k] = 0.0
    if not ftc and prev == FTC:
        for k in range(4):
            x[S_DQ_INT + k] = 0.0
    h = prm[P_H]
    w = omega0 + 0.5 * alpha * n * h
    done = False
    if mask == 0 and prm[P_SWITCHING] == 0.0:
        done, pcu, e_in = _drive_healthy(x, prm, t_ref, w, theta0, True, torques)
        if not done:
            done, pcu, e_in = _drive_healthy(x, prm, t_ref, w, theta0, False, torques)
    if not done:
        pcu, e_in = _drive_substeps(x, prm, mask, ftc, t_ref, w, theta0, itab[mask],
                                    itab[mask, 5], ftab[T_AD, mask], ftab[T_BD, mask],
                                    ftab[T_LAA, mask], ftab[T_ADU, mask], ftab[T_BDU, mask],
                                    torques)
    # _iq: q-currents in the two Park frames at the tick end
    sq = math.sqrt(2.0 / 5.0)
    am = bm = as_ = bs = 0.0
    for k in range(5):
        ik = x[S_I + k]
        am += prm[P_TRIG + k] * ik
        bm += prm[P_TRIG + 5 + k] * ik
        as_ += prm[P_TRIG + 10 + k] * ik
        bs += prm[P_TRIG + 15 + k] * ik
    am, bm, as_, bs = sq * am, sq * bm, sq * as_, sq * bs
    th = prm[P_P] * (theta0 + w * n * h)
    x[S_IQM] = -math.sin(th) * am + math.cos(th) * bm
    x[S_IQS] = -math.sin(3 * th) * as_ + math.cos(3 * th) * bs
    x[S_SPEED_INT], x[S_TREF], x[S_DTORQUE] = speed_int, t_ref, torques[n - 1]
    x[S_TEMP] = _thermal_step(prm, x[S_TEMP], pcu)
    x[S_DMODE] = mode
    x[S_EIN] = x[S_EIN] + e_in


def _load_tick(x, prm, tl_ref, enable, omega, tl):
    """``DCLoadModel.tick`` on the state vector; fills ``tl`` (one per substep)."""
    n = int(prm[P_N])
    if not enable:
        x[S_IA] = x[S_LINT] = x[S_VA] = x[S_LMODE] = 0.0
        for k in range(n):
            tl[k] = 0.0
        return
    i_max, kphi, h = prm[P_DC_IMAX], prm[P_DC_KPHI], prm[P_H]
    i_ref = max(-i_max, min(i_max, -tl_ref / kphi))
    emf = kphi * omega
    a, b = prm[P_DC_A], prm[P_DC_B]
    ia, integ, energy, va = x[S_IA], x[S_LINT], 0.0, 0.0
    for k in range(n):
        va, integ = _pi_step(prm[P_DC_KP], prm[P_DC_KI], prm[P_DC_LIM], integ, i_ref - ia, h,
                             emf)
        ia_new = a * ia + b * (va - emf)
        energy += va * 0.5 * (ia + ia_new)
        ia = ia_new
        tl[k] = -kphi * ia
    x[S_IA], x[S_LINT], x[S_VA], x[S_LMODE] = ia, integ, va, 1.0
    x[S_EOUT] = x[S_EOUT] - energy * h


def _bench_tick(x, prm, itab, ftab):
    """``BenchModel.step`` (electrical) on the state vector ``x`` (its command slots ``C_*``
    filled), in place."""
    n = int(prm[P_N])
    mask = int(x[C_MASK])
    omega0, theta0 = x[S_OMEGA], x[S_THETA]
    alpha = (x[S_TORQUE] - x[S_TL] - prm[P_FB] * omega0) / prm[P_JB]
    w_mid = omega0 + 0.5 * alpha * prm[P_DTICK]
    out = np.empty((2, n))
    torques, tl = out[0], out[1]
    _drive_tick(x, prm, x[C_SPEED], x[C_DRIVE] != 0.0, x[C_FTC] != 0.0, mask, omega0, alpha,
                theta0, x[C_TORQUE], itab, ftab, torques)
    _load_tick(x, prm, x[C_TL], x[C_LOAD] != 0.0, w_mid, tl)
    t_prev, l_prev = x[S_TORQUE], x[S_TL]
    a, b, c, d = prm[P_SH_A], prm[P_SH_B], prm[P_SH_C], prm[P_SH_D]
    omega, theta = omega0, theta0
    for k in range(n):
        net = 0.5 * (torques[k] + t_prev - tl[k] - l_prev)
        t_prev, l_prev = torques[k], tl[k]
        theta += d * omega + c * net
        omega = a * omega + b * net
    x[S_OMEGA], x[S_THETA], x[S_TORQUE], x[S_TL] = omega, theta, t_prev, l_prev


if njit is not None:
    _jit = njit(cache=True, nogil=True)
    _pi_step = _jit(_pi_step)
    _thermal_step = _jit(_thermal_step)
    _eps_at = _jit(_eps_at)
    _refs = _jit(_refs)
    _matvec2 = _jit(_matvec2)
    _drive_healthy = _jit(_drive_healthy)
    _drive_substeps = _jit(_drive_substeps)
    _drive_tick = _jit(_drive_tick)
    _load_tick = _jit(_load_tick)
    _bench_tick = _jit(_bench_tick)

bench_tick = _bench_tick
pi_step, drive_healthy, drive_substeps = _pi_step, _drive_healthy, _drive_substeps
drive_tick, load_tick = _drive_tick, _load_tick
