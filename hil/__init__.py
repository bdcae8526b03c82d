"""ENPS HiL runtime: emulate an electric naval propulsion system on a 5-phase PMSM test bench.

Implements Nounou et al., "Emulation of an Electric Naval Propulsion System based on a Multiphase
Machine under Healthy and Faulty Operating Conditions", IEEE TVT 2018 (equation numbers in the
code are the paper's).
"""

__version__ = "0.1.0"

# compiled copies of the per-tick modules, where `hil compile` built them (hil.compiled)
from hil import compiled as _compiled  # noqa: E402

_compiled.install()
