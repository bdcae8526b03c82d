"""5-phase PMSM of the bench (paper §II.B.3, Table II): natural-frame and decoupled models.

Two independent continuous-time models, used as references and by the tests; the fast
discretised stepping of the drive lives in :mod:`hil.machines.drive`.

* Natural frame, eq. 13: ``v = Rs·i + [L]·di/dt + e`` with the circulant inductance matrix
  (L on the diagonal, M1 between adjacent phases at ±2π/5, M2 between phases at ±4π/5) and a
  wye connection (Σi = 0). The inputs are the inverter's *pole* voltages (leg to DC−); the
  neutral-point voltage follows from the wye constraint over the connected phases, so an open
  phase (no current, floating terminal) is just a phase left out of the constraint.
* Decoupled, eq. 17–20: the main (dm, qm) and secondary (ds, qs) machines in the generalised
  Park frames of :mod:`hil.machines.transforms`, with Λm, Λs of eq. 18. Healthy mode only.

Back-EMF (first and third harmonic). The magnet flux linked by phase k (k = 0..4 for a..e) is
ψk = Ψ1·cos(θ − kδ) + Ψ3·cos(3(θ − kδ)), θ = p·θmech, so ek = dψk/dt = Ω·εk(θ) with
εk = −pΨ1·sin(θ − kδ) − 3pΨ3·sin(3(θ − kδ)) in V·s/rad (per mechanical rad/s) and the torque
is T = e·i/Ω = ε·i (eq. 14, 25). Choice of Ψ1, Ψ3 (Table II gives none; see profiles/bench.yaml):
E1 = 25 V peak at 1000 rpm, E3 = E1/5. At the rated point (2.86 N·m) the optimal currents are
4.6 A (first harmonic) and 0.92 A (third) peak, the steady-state voltages (eq. 20, di/dt = 0)
28.7 V and 5.8 V peak, and their sum needs at most 48.3 V between the highest and the lowest
phase at any instant — the 5-leg VSI can give Udc = 60 V there, a 24 % headroom for the speed
loop's transients and for the larger faulted-mode voltages (tests/machines/test_pmsm.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.config import param
from hil.machines.transforms import DELTA

__all__ = ["PMSMParams", "inductance_matrix", "plane_inductances", "emf_shape", "torque",
           "natural_derivative", "decoupled_derivative", "decoupled_torque", "connected"]

_K = np.arange(5)


@dataclass(frozen=True)
class PMSMParams:
    """Rated data and parameters of the 5-phase PMSM (Table II) plus the back-EMF harmonics."""

    p_rated: float = param(300.0, unit="W", ge=10.0, le=1e5,
                           doc="rated power (Table II); 10 W-100 kW: the machines of a lab bench")
    udc: float = param(60.0, unit="V", ge=5.0, le=1500.0,
                       doc="inverter DC-bus voltage (Table II); up to the 1.5 kV low-voltage DC limit")
    n_rated_rpm: float = param(1000.0, unit="rpm", ge=10.0, le=30000.0,
                               doc="rated speed (Table II); 10-30 000 rpm: electrical machines")
    pole_pairs: int = param(3, ge=1, le=50, doc="pole-pair number p (Table II); 50: a large torque motor")
    rs: float = param(0.8, unit="ohm", ge=1e-4, le=100.0,
                      doc="stator resistance (Table II); 0.1 mohm-100 ohm: machines of 10 W-100 kW")
    l: float = param(1.1e-3, unit="H", ge=1e-6, le=1.0,
                     doc="phase self-inductance (Table II); 1 µH-1 H: machines of 10 W-100 kW")
    m1: float = param(0.03e-3, unit="H", ge=0, le=1.0,
                      doc="mutual, adjacent phases ±2π/5 (Table II); below the self-inductance's bound")
    m2: float = param(0.22e-3, unit="H", ge=0, le=1.0,
                      doc="mutual, phases at ±4π/5 (Table II); below the self-inductance's bound")
    j: float = param(0.004, unit="kg·m²", ge=1e-5, le=10.0,
                     doc="rotor inertia (Table II); 10⁻⁵-10 kg·m²: rotors of 10 W-100 kW")
    f: float = param(0.0024, unit="N·m·s/rad", ge=0, le=10.0,
                     doc="viscous friction (Table II); 10: a 100 kW machine losing it all at 1000 rpm")
    psi1: float = param(0.0796, unit="Wb", ge=1e-4, le=10.0,
                        doc="magnet flux linkage, 1st harmonic peak; 0.1 mWb-10 Wb: magnets of 10 W-100 kW")
    psi3: float = param(0.0053, unit="Wb", ge=0, le=10.0,
                        doc="magnet flux linkage, 3rd harmonic peak; bounded as the first")

    def __post_init__(self):
        lz, lm, ls = plane_inductances(self)
        if min(lz, lm, ls) <= 0.0:
            raise ValueError("l, m1, m2 give a non-positive plane inductance (eq. 18)")

    @property
    def omega_rated(self) -> float:
        """Rated mechanical speed in rad/s."""
        return self.n_rated_rpm * 2.0 * math.pi / 60.0

    @property
    def torque_rated(self) -> float:
        """Rated torque Pn/Ωn in N·m (2.86 N·m for Table II)."""
        return self.p_rated / self.omega_rated


def inductance_matrix(m: PMSMParams) -> np.ndarray:
    """[L] of eq. 13 (circulant: L, M1, M2, M2, M1)."""
    row = np.array([m.l, m.m1, m.m2, m.m2, m.m1])
    return np.array([np.roll(row, k) for k in range(5)])


def plane_inductances(m: PMSMParams) -> tuple[float, float, float]:
    """(Λz, Λm, Λs): the eigenvalues of [L] on the zero-sequence, main and secondary planes.

    Eq. 18 as printed, Λm = L − 2[M1·cos(3π/5) + M2·cos(π/5)] and
    Λs = L − 2[M1·cos(π/5) + M2·cos(3π/5)], equals the circulant eigenvalues
    L + 2M1·cos(2π/5) + 2M2·cos(4π/5) and L + 2M1·cos(4π/5) + 2M2·cos(2π/5) (since
    cos(3π/5) = −cos(2π/5), cos(π/5) = −cos(4π/5)). Λz is L + 2M1 + 2M2 (the paper writes the
    leakage Lls; it never matters in a wye machine, where iz = 0).
    """
    lz = m.l + 2.0 * m.m1 + 2.0 * m.m2
    lm = m.l - 2.0 * (m.m1 * math.cos(3 * math.pi / 5) + m.m2 * math.cos(math.pi / 5))
    ls = m.l - 2.0 * (m.m1 * math.cos(math.pi / 5) + m.m2 * math.cos(3 * math.pi / 5))
    return lz, lm, ls


def emf_shape(m: PMSMParams, theta: float) -> np.ndarray:
    """ε(θ) of eq. 25: back-EMF per mechanical rad/s of each phase (V·s/rad), θ electrical."""
    x = theta - _K * DELTA
    p = m.pole_pairs
    return -p * m.psi1 * np.sin(x) - 3 * p * m.psi3 * np.sin(3 * x)


def torque(m: PMSMParams, i: np.ndarray, theta: float) -> float:
    """Electromagnetic torque T = ε·i (eq. 14, 25)."""
    return float(emf_shape(m, theta) @ np.asarray(i, dtype=float))


def connected(open_mask: int) -> np.ndarray:
    """Boolean array of the connected phases; bit k of ``open_mask`` set = phase k open."""
    return np.array([not (open_mask >> k) & 1 for k in range(5)])


def natural_derivative(m: PMSMParams, i: np.ndarray, u_pole: np.ndarray, theta: float,
                       omega: float, open_mask: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 13 with a wye neutral: (di/dt, phase-to-neutral voltages) for pole voltages ``u_pole``.

    The connected phases A satisfy L_AA·di_A/dt = u_A − vn − Rs·i_A − e_A and Σ di_A/dt = 0,
    which fixes the neutral voltage vn. An open phase carries no current; its terminal floats at
    the voltage it sees, e_k + Σ_j L_kj·di_j/dt (returned as its phase-to-neutral voltage).
    """
    con = connected(open_mask)
    L = inductance_matrix(m)
    e = omega * emf_shape(m, theta)
    di = np.zeros(5)
    v = e.copy()
    if con.sum() >= 2:
        laa = L[np.ix_(con, con)]
        rhs = np.asarray(u_pole, dtype=float)[con] - m.rs * np.asarray(i, dtype=float)[con] - e[con]
        inv = np.linalg.inv(laa)
        ones = np.ones(con.sum())
        vn = ones @ inv @ rhs / (ones @ inv @ ones)
        di[con] = inv @ (rhs - vn)
        v = e + L[:, con] @ di[con]
        v[con] = np.asarray(u_pole, dtype=float)[con] - vn
    return di, v


def decoupled_derivative(m: PMSMParams, idq: np.ndarray, vdq: np.ndarray,
                         omega: float) -> np.ndarray:
    """Eq. 20: d/dt of (idm, iqm, ids, iqs) for (vdm, vqm, vds, vqs); ω mechanical.

    Back-EMF in these frames (flux on +d): Edm = Eds = 0, Eqm = ωe·√(5/2)·Ψ1,
    Eqs = 3ωe·√(5/2)·Ψ3, ωe = p·ω.
    """
    _, lm, ls = plane_inductances(m)
    we = m.pole_pairs * omega
    k = math.sqrt(2.5)
    idm, iqm, ids, iqs = idq
    vdm, vqm, vds, vqs = vdq
    return np.array([
        (vdm - m.rs * idm + we * lm * iqm) / lm,
        (vqm - m.rs * iqm - we * lm * idm - we * k * m.psi1) / lm,
        (vds - m.rs * ids + 3 * we * ls * iqs) / ls,
        (vqs - m.rs * iqs - 3 * we * ls * ids - 3 * we * k * m.psi3) / ls,
    ])


def decoupled_torque(m: PMSMParams, idq: np.ndarray) -> float:
    """Tm + Ts of eq. 19 in the d–q frames: √(5/2)·p·(Ψ1·iqm + 3Ψ3·iqs)."""
    return math.sqrt(2.5) * m.pole_pairs * (m.psi1 * idq[1] + 3 * m.psi3 * idq[3])
