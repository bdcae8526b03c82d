"""Wageningen B-series fixed-pitch propeller: open-water KT, KQ, η0 and the shaft loads.

Paper eq. 1-3 and 6 (Tp = KT ρ D⁴ n², Qp = KQ ρ D⁵ n², η0 = J KT / (2π KQ), J = Va / (n D)),
with KT and KQ from the Oosterveld & van Oossanen (1975) regression polynomials (eq. 4-5), 39
terms for KT and 47 for KQ, valid for Z 2-7, P/D 0.5-1.4, Ae/A0 0.3-1.05 at Rn = 2·10⁶, and the
optional Reynolds-number correction ΔKT, ΔKQ for Rn > 2·10⁶.

Coefficient source: M.M. Bernitsas, D. Ray, P. Kinley, "KT, KQ and efficiency curves for the
Wageningen B-series propellers", Univ. of Michigan, Dept. of Naval Architecture and Marine
Engineering, report 237, 1981 (tables of the 1975 polynomials). Transcribed from two
independent public copies that agree digit by digit on all 86 terms: cybergalactic/MSS
``GNC/utils/WageningData.txt`` (T.I. Fossen's MSS toolbox) and jonny-dc/BEMT
``Wageningen_KTKQ.m``. (Other public copies carry typos, e.g. 0.0010903 for the KQ term
0.00110903 J³(P/D)³Z, or 0.00005652229 for the KT term 0.0000565229.)

Because Z, P/D and Ae/A0 are fixed for a given propeller, both polynomials collapse into cubics
in J; they are compiled once when :class:`PropellerParams` is built and evaluated by Horner's rule
(the simulation calls :func:`propeller_loads` every tick).

Outside the first quadrant (the polynomials' domain is n > 0, 0 ≤ J ≤ J0 where KT(J0) = 0) the
loads are written as polynomials in (n, a) with a = Va/D, so every point of the (n, Va) plane,
n = 0 included, has a finite value:

* 0 ≤ J ≤ J0, n > 0: the B-series polynomials, Tp = ρ D⁴ n² KT(J).
* J > J0 (ship faster than the zero-thrust advance, windmilling, shaft stopped with way on):
  KT and KQ continue past J0 with the polynomial's value and slope (C¹) plus a quadratic term,
  KT = KT'(J0) x − kT x², KQ = KQ(J0) + KQ'(J0) x − kQ x², x = J − J0. Multiplied by n² these
  become Tp = ρ D⁴ (KT'(J0) x̃ n − kT x̃²) with x̃ = a − J0 n, which at n = 0 is the drag of a
  locked propeller, −kT ρ D² Va², and a negative (driving) torque −kQ ρ D³ Va²: the flow turns
  the propeller forwards, so a free shaft windmills where KQ = 0, just past J0.
  kT = −CT*(90°) π/8 and kQ = −CQ*(90°) π/8 come from the locked-propeller four-quadrant
  coefficients CT* = T / (½ρ Va² A0), CQ* = Q / (½ρ Va² A0 D) (parameters ``ct_locked``,
  ``cq_locked``; assumed, see the profile).
* J < 0, n ≥ 0 (ship moving astern, shaft turning ahead): KT(0) + KT'(0) J + kT J², same for KQ,
  so a locked propeller drags against the flow from astern symmetrically to ahead.
* n < 0 (reversed shaft): a mirror model, Tp(n, Va) = −Tp(−n, −Va), Qp(n, Va) = −Qp(−n, −Va):
  turning astern into water coming from astern is treated like the ahead case. A real B-series
  screw is less efficient astern (its sections are not symmetric); this model does not know it.

The extensions are not B-series data: they keep the loads continuous, signed sensibly and
finite (never NaN) where the simulation may pass (start-up, coast-down, crash stop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil.config import param

# plain floats take the per-tick path; a tuple, built once (a union is rebuilt per call)
_SCALAR = (float, int)

__all__ = [
    "PropellerParams",
    "open_water",
    "efficiency",
    "propeller_loads",
    "blade_reynolds_number",
    "reynolds_correction",
    "KT_TERMS",
    "KQ_TERMS",
]

# (C, s, t, u, v): C · J^s · (P/D)^t · (Ae/A0)^u · Z^v, Rn = 2·10⁶ (Bernitsas et al. 1981).
KT_TERMS: tuple[tuple[float, int, int, int, int], ...] = (
    (+0.00880496, 0, 0, 0, 0),
    (-0.204554, 1, 0, 0, 0),
    (+0.166351, 0, 1, 0, 0),
    (+0.158114, 0, 2, 0, 0),
    (-0.147581, 2, 0, 1, 0),
    (-0.481497, 1, 1, 1, 0),
    (+0.415437, 0, 2, 1, 0),
    (+0.0144043, 0, 0, 0, 1),
    (-0.0530054, 2, 0, 0, 1),
    (+0.0143481, 0, 1, 0, 1),
    (+0.0606826, 1, 1, 0, 1),
    (-0.0125894, 0, 0, 1, 1),
    (+0.0109689, 1, 0, 1, 1),
    (-0.133698, 0, 3, 0, 0),
    (+0.00638407, 0, 6, 0, 0),
    (-0.00132718, 2, 6, 0, 0),
    (+0.168496, 3, 0, 1, 0),
    (-0.0507214, 0, 0, 2, 0),
    (+0.0854559, 2, 0, 2, 0),
    (-0.0504475, 3, 0, 2, 0),
    (+0.010465, 1, 6, 2, 0),
    (-0.00648272, 2, 6, 2, 0),
    (-0.00841728, 0, 3, 0, 1),
    (+0.0168424, 1, 3, 0, 1),
    (-0.00102296, 3, 3, 0, 1),
    (-0.0317791, 0, 3, 1, 1),
    (+0.018604, 1, 0, 2, 1),
    (-0.00410798, 0, 2, 2, 1),
    (-0.000606848, 0, 0, 0, 2),
    (-0.0049819, 1, 0, 0, 2),
    (+0.0025983, 2, 0, 0, 2),
    (-0.000560528, 3, 0, 0, 2),
    (-0.00163652, 1, 2, 0, 2),
    (-0.000328787, 1, 6, 0, 2),
    (+0.000116502, 2, 6, 0, 2),
    (+0.000690904, 0, 0, 1, 2),
    (+0.00421749, 0, 3, 1, 2),
    (+0.0000565229, 3, 6, 1, 2),
    (-0.00146564, 0, 3, 2, 2),
)

KQ_TERMS: tuple[tuple[float, int, int, int, int], ...] = (
    (+0.00379368, 0, 0, 0, 0),
    (+0.00886523, 2, 0, 0, 0),
    (-0.032241, 1, 1, 0, 0),
    (+0.00344778, 0, 2, 0, 0),
    (-0.0408811, 0, 1, 1, 0),
    (-0.108009, 1, 1, 1, 0),
    (-0.0885381, 2, 1, 1, 0),
    (+0.188561, 0, 2, 1, 0),
    (-0.00370871, 1, 0, 0, 1),
    (+0.00513696, 0, 1, 0, 1),
    (+0.0209449, 1, 1, 0, 1),
    (+0.00474319, 2, 1, 0, 1),
    (-0.00723408, 2, 0, 1, 1),
    (+0.00438388, 1, 1, 1, 1),
    (-0.0269403, 0, 2, 1, 1),
    (+0.0558082, 3, 0, 1, 0),
    (+0.0161886, 0, 3, 1, 0),
    (+0.00318086, 1, 3, 1, 0),
    (+0.015896, 0, 0, 2, 0),
    (+0.0471729, 1, 0, 2, 0),
    (+0.0196283, 3, 0, 2, 0),
    (-0.0502782, 0, 1, 2, 0),
    (-0.030055, 3, 1, 2, 0),
    (+0.0417122, 2, 2, 2, 0),
    (-0.0397722, 0, 3, 2, 0),
    (-0.00350024, 0, 6, 2, 0),
    (-0.0106854, 3, 0, 0, 1),
    (+0.00110903, 3, 3, 0, 1),
    (-0.000313912, 0, 6, 0, 1),
    (+0.0035985, 3, 0, 1, 1),
    (-0.00142121, 0, 6, 1, 1),
    (-0.00383637, 1, 0, 2, 1),
    (+0.0126803, 0, 2, 2, 1),
    (-0.00318278, 2, 3, 2, 1),
    (+0.00334268, 0, 6, 2, 1),
    (-0.00183491, 1, 1, 0, 2),
    (+0.000112451, 3, 2, 0, 2),
    (-0.0000297228, 3, 6, 0, 2),
    (+0.000269551, 1, 0, 1, 2),
    (+0.00083265, 2, 0, 1, 2),
    (+0.00155334, 0, 2, 1, 2),
    (+0.000302683, 0, 6, 1, 2),
    (-0.0001843, 0, 0, 2, 2),
    (-0.000425399, 0, 3, 2, 2),
    (+0.0000869243, 3, 3, 2, 2),
    (-0.0004659, 0, 6, 2, 2),
    (+0.0000554194, 1, 6, 2, 2),
)

# Reynolds-number correction above Rn = 2·10⁶ (same source, after Oosterveld & van Oossanen
# 1975), with L = log10(Rn) − 0.301. Rows (C, s, t, u, v, m): C · J^s (P/D)^t (Ae/A0)^u Z^v L^m.
# The public copies disagree on the power of L in the −0.0000276305 Z (Ae/A0) J² term of ΔKT
# (jonny-dc/BEMT has L, leonardolombardi07/heliceb-automation-frontend and most others L²).
# L² is taken: only with it does ΔKT nearly vanish at Rn = 2·10⁶, where the base polynomials
# were fitted (|ΔKT| ≤ 1.3·10⁻³ over the valid range, 3.5·10⁻⁴ for B4-80 P/D 0.9; with L it
# reaches 1.3·10⁻²). The correction is evaluated at one fixed blade Rn (``reynolds_number``),
# so KT(J) and KQ(J) stay fixed cubics: Rn enters only through log10 and the whole correction
# is ~1-2 % of KQ, less than its variation over a cycle would justify tracking per tick.
_DKT_TERMS: tuple[tuple[float, int, int, int, int, int], ...] = (
    (+0.000353485, 0, 0, 0, 0, 0),
    (-0.00333758, 2, 0, 1, 0, 0),
    (-0.00478125, 1, 1, 1, 0, 0),
    (+0.000257792, 2, 0, 1, 0, 2),
    (+0.0000643192, 2, 6, 0, 0, 1),
    (-0.0000110636, 2, 6, 0, 0, 2),
    (-0.0000276305, 2, 0, 1, 1, 2),
    (+0.0000954, 1, 1, 1, 1, 1),
    (+0.0000032049, 1, 3, 1, 2, 1),
)
_DKQ_TERMS: tuple[tuple[float, int, int, int, int, int], ...] = (
    (-0.000591412, 0, 0, 0, 0, 0),
    (+0.00696898, 0, 1, 0, 0, 0),
    (-0.0000666654, 0, 6, 0, 1, 0),
    (+0.0160818, 0, 0, 2, 0, 0),
    (-0.000938091, 0, 1, 0, 0, 1),
    (-0.00059593, 0, 2, 0, 0, 1),
    (+0.0000782099, 0, 2, 0, 0, 2),
    (+0.0000052199, 2, 0, 1, 1, 1),
    (-0.00000088528, 1, 1, 1, 1, 2),
    (+0.0000230171, 0, 6, 0, 1, 1),
    (-0.00000184341, 0, 6, 0, 1, 2),
    (-0.00400252, 0, 0, 2, 0, 1),
    (+0.000220915, 0, 0, 2, 0, 2),
)

# Blade chord at 0.75 R of a B-series screw, c = 2.073 (Ae/A0) D / Z (Bernitsas et al. 1981),
# the length of the Reynolds number the correction is defined with.
_CHORD_075_FACTOR = 2.073
_RN_BASE = 2.0e6


@dataclass(frozen=True)
class PropellerParams:
    """A Wageningen B-series screw (Table I of the paper) and its compiled open-water curves."""

    D: float = param(unit="m", ge=0.05, le=15.0,
                     doc="propeller diameter Dp; 5 cm-15 m: model screws to the largest ships' (~11 m)")
    Z: int = param(ge=2, le=7, doc="number of blades (polynomial range 2-7)")
    pd: float = param(ge=0.5, le=1.4, doc="pitch ratio P/D (polynomial range 0.5-1.4)")
    ae_a0: float = param(ge=0.3, le=1.05, doc="expanded blade area ratio Ae/A0 (0.3-1.05)")
    rho: float = param(1025.0, unit="kg/m^3", ge=950.0, le=1250.0,
                       doc="water density; liquid water, hot fresh (958) to Dead Sea brine (1240)")
    reynolds_correction: bool = param(False, doc="add ΔKT, ΔKQ of Oosterveld & van Oossanen")
    reynolds_number: float = param(_RN_BASE, ge=_RN_BASE, le=1e10,
                                   doc="blade Rn at 0.75R the correction is evaluated at")
    ct_locked: float = param(-0.7, lt=0, ge=-3,
                             doc="CT* of the locked propeller at β = 90° (drag, extension)")
    cq_locked: float = param(-0.08, lt=0, ge=-1,
                             doc="CQ* of the locked propeller at β = 90° (extension)")
    # Compiled in __post_init__ (not profile keys): ascending powers of J.
    kt_coeffs: tuple[float, ...] = field(init=False, repr=False, compare=False)
    kq_coeffs: tuple[float, ...] = field(init=False, repr=False, compare=False)
    j0: float = field(init=False, repr=False, compare=False)  # zero-thrust advance ratio
    _ext: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        kt = _collapse(KT_TERMS, self.pd, self.ae_a0, self.Z)
        kq = _collapse(KQ_TERMS, self.pd, self.ae_a0, self.Z)
        if self.reynolds_correction:
            L = math.log10(self.reynolds_number) - 0.301
            kt += _collapse_re(_DKT_TERMS, self.pd, self.ae_a0, self.Z, L)
            kq += _collapse_re(_DKQ_TERMS, self.pd, self.ae_a0, self.Z, L)
        j0 = _zero_thrust_j(kt)
        if j0 is None:
            raise ValueError(f"the B-series polynomial for Z={self.Z}, P/D={self.pd:g}, "
                             f"Ae/A0={self.ae_a0:g} has no zero-thrust advance ratio in (0, 2]")
        dkt, dkq = np.polynomial.polynomial.polyder(kt), np.polynomial.polynomial.polyder(kq)
        pv = np.polynomial.polynomial.polyval
        k_t = -self.ct_locked * math.pi / 8.0  # KT ≈ −kT J² for J ≫ J0
        k_q = -self.cq_locked * math.pi / 8.0
        ext = (
            float(pv(j0, dkt)),             # KT'(J0)
            float(pv(j0, kq)),              # KQ(J0)
            float(pv(j0, dkq)),             # KQ'(J0)
            k_t, k_q,
            float(kt[0]), float(kt[1]),     # KT(0), KT'(0)
            float(kq[0]), float(kq[1]),     # KQ(0), KQ'(0)
            self.rho * self.D ** 4,
            self.rho * self.D ** 5,
            1.0 / self.D,
        )
        object.__setattr__(self, "kt_coeffs", tuple(float(c) for c in kt))
        object.__setattr__(self, "kq_coeffs", tuple(float(c) for c in kq))
        object.__setattr__(self, "j0", float(j0))
        object.__setattr__(self, "_ext", ext)


def _collapse(terms, pd: float, ae: float, z: int) -> np.ndarray:
    """Sum the terms sharing a power of J: coefficients of a cubic in J, ascending."""
    c = np.zeros(4)
    for C, s, t, u, v in terms:
        c[s] += C * pd ** t * ae ** u * z ** v
    return c


def _collapse_re(terms, pd: float, ae: float, z: int, L: float) -> np.ndarray:
    c = np.zeros(4)
    for C, s, t, u, v, m in terms:
        c[s] += C * pd ** t * ae ** u * z ** v * L ** m
    return c


def _zero_thrust_j(kt: np.ndarray) -> float | None:
    roots = np.polynomial.polynomial.polyroots(kt)
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-12 and 0.0 < r.real <= 2.0)
    return real[0] if real else None


def reynolds_correction(p: PropellerParams, J: Any, rn: float) -> tuple[Any, Any]:
    """(ΔKT, ΔKQ) of Oosterveld & van Oossanen at blade Reynolds number ``rn`` (no clamping)."""
    L = math.log10(rn) - 0.301
    dkt = _collapse_re(_DKT_TERMS, p.pd, p.ae_a0, p.Z, L)
    dkq = _collapse_re(_DKQ_TERMS, p.pd, p.ae_a0, p.Z, L)
    pv = np.polynomial.polynomial.polyval
    return pv(J, dkt), pv(J, dkq)


def blade_reynolds_number(p: PropellerParams, omega_rad_s: float, va_m_s: float,
                          nu_m2_s: float) -> float:
    """Rn = c0.75 √(Va² + (0.75 π n D)²) / ν with c0.75 = 2.073 (Ae/A0) D / Z."""
    n = omega_rad_s / (2.0 * math.pi)
    chord = _CHORD_075_FACTOR * p.ae_a0 * p.D / p.Z
    return chord * math.hypot(va_m_s, 0.75 * math.pi * n * p.D) / nu_m2_s


def open_water(p: PropellerParams, J: Any) -> tuple[Any, Any]:
    """(KT, KQ) at advance ratio J (float or array), n > 0, including the extensions.

    0 ≤ J ≤ J0 is the B-series polynomial; J > J0 and J < 0 are the documented extensions.
    """
    k0, k1, k2, k3 = p.kt_coeffs
    q0, q1, q2, q3 = p.kq_coeffs
    dkt0, kq0, dkq0, k_t, k_q, t0, t1, qq0, qq1 = p._ext[:9]
    j0 = p.j0
    if isinstance(J, _SCALAR):
        J = float(J)
        if J < 0.0:
            return t0 + J * (t1 + k_t * J), qq0 + J * (qq1 + k_q * J)
        if J <= j0:
            return k0 + J * (k1 + J * (k2 + J * k3)), q0 + J * (q1 + J * (q2 + J * q3))
        x = J - j0
        return x * (dkt0 - k_t * x), kq0 + x * (dkq0 - k_q * x)
    J = np.asarray(J, dtype=float)
    x = J - j0
    kt = np.where(J < 0.0, t0 + J * (t1 + k_t * J),
                  np.where(J <= j0, k0 + J * (k1 + J * (k2 + J * k3)), x * (dkt0 - k_t * x)))
    kq = np.where(J < 0.0, qq0 + J * (qq1 + k_q * J),
                  np.where(J <= j0, q0 + J * (q1 + J * (q2 + J * q3)),
                           kq0 + x * (dkq0 - k_q * x)))
    return kt, kq


def efficiency(p: PropellerParams, J: Any) -> Any:
    """Open-water efficiency η0 = J KT / (2π KQ) (eq. 3) on 0 ≤ J ≤ J0; 0 elsewhere.

    Outside the propulsive range (J < 0, J > J0) an efficiency has no meaning; 0 keeps it finite.
    """
    kt, kq = open_water(p, J)
    Ja = np.asarray(J, dtype=float)
    ok = (Ja >= 0.0) & (Ja <= p.j0) & (np.asarray(kq) > 0.0)
    eta = np.where(ok, Ja * np.asarray(kt) / (2.0 * math.pi * np.where(ok, kq, 1.0)), 0.0)
    return float(eta) if np.ndim(eta) == 0 else eta


def propeller_loads(p: PropellerParams, omega_rad_s: Any, va_m_s: Any) -> tuple[Any, Any]:
    """Thrust Tp [N] and torque Qp [N·m] at shaft speed ω and advance speed Va (eq. 1, 2, 6).

    Qp is the load torque: positive when it opposes positive (ahead) rotation. Floats give
    floats (the per-tick path, no numpy); arrays broadcast. Defined on the whole (ω, Va) plane.
    """
    if isinstance(omega_rad_s, _SCALAR) and isinstance(va_m_s, _SCALAR):
        n = omega_rad_s * _INV_2PI
        if n < 0.0:
            tp, qp = _loads_ahead(p, -n, -va_m_s)
            return -tp, -qp
        return _loads_ahead(p, n, float(va_m_s))
    return _loads_array(p, np.asarray(omega_rad_s, dtype=float), np.asarray(va_m_s, dtype=float))


_INV_2PI = 1.0 / (2.0 * math.pi)


def _loads_ahead(p: PropellerParams, n: float, va: float) -> tuple[float, float]:
    """Loads for n ≥ 0 (floats)."""
    dkt0, kq0, dkq0, k_t, k_q, t0, t1, qq0, qq1, rd4, rd5, inv_d = p._ext
    a = va * inv_d  # advance rate Va/D [1/s]; J = a / n
    if a < 0.0:
        return (rd4 * (n * (t0 * n + t1 * a) + k_t * a * a),
                rd5 * (n * (qq0 * n + qq1 * a) + k_q * a * a))
    x = a - p.j0 * n
    if x <= 0.0:  # 0 ≤ J ≤ J0 (n > 0, or n = a = 0)
        if n == 0.0:
            return 0.0, 0.0
        J = a / n
        k0, k1, k2, k3 = p.kt_coeffs
        q0, q1, q2, q3 = p.kq_coeffs
        n2 = n * n
        return (rd4 * n2 * (k0 + J * (k1 + J * (k2 + J * k3))),
                rd5 * n2 * (q0 + J * (q1 + J * (q2 + J * q3))))
    return (rd4 * x * (dkt0 * n - k_t * x),
            rd5 * (kq0 * n * n + x * (dkq0 * n - k_q * x)))


def _loads_array(p: PropellerParams, omega: np.ndarray, va: np.ndarray) -> tuple[Any, Any]:
    omega, va = np.broadcast_arrays(omega, va)
    sign = np.where(omega < 0.0, -1.0, 1.0)
    n = np.abs(omega) * _INV_2PI
    a = sign * va / p.D
    dkt0, kq0, dkq0, k_t, k_q, t0, t1, qq0, qq1, rd4, rd5, _ = p._ext
    k0, k1, k2, k3 = p.kt_coeffs
    q0, q1, q2, q3 = p.kq_coeffs
    x = a - p.j0 * n
    # J only feeds the polynomial branch (0 ≤ J ≤ J0): clip so the masked branches stay finite.
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        J = np.clip(a / np.where(n > 0.0, n, 1.0), 0.0, p.j0)
    n2 = n * n
    tp = np.where(a < 0.0, rd4 * (n * (t0 * n + t1 * a) + k_t * a * a),
                  np.where(x <= 0.0, rd4 * n2 * (k0 + J * (k1 + J * (k2 + J * k3))),
                           rd4 * x * (dkt0 * n - k_t * x)))
    qp = np.where(a < 0.0, rd5 * (n * (qq0 * n + qq1 * a) + k_q * a * a),
                  np.where(x <= 0.0, rd5 * n2 * (q0 + J * (q1 + J * (q2 + J * q3))),
                           rd5 * (kq0 * n2 + x * (dkq0 * n - k_q * x))))
    tp, qp = sign * tp, sign * qp
    if tp.ndim == 0:
        return float(tp), float(qp)
    return tp, qp
