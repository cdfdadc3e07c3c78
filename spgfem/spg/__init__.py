"""Smoothed Particle Galerkin soil core (SPG.md): particles from a mesh, linked-cell neighbour
search, RK shape functions (S, G as CSR), direct nodal integration with the displacement-smoothing
stabilisation, VCI, Lagrangian/updated reference, bond failure, and the SPG force provider."""
import os as _os

# The SPG kernels are short parallel regions called every step. With numba's OpenMP layer the
# default (spinning) wait policy collapses on a shared, oversubscribed machine: a 100k-particle
# copy took 4–15 ms instead of 0.2 ms (measured, load ≈ 3 on 2 cores). PASSIVE fixes that; it is
# only a default (an explicit OMP_WAIT_POLICY wins) and must be set before the first parallel call.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .operators import SPGOperators, support_sizes
from .options import SPGOptions
from .part import SPGPart

__all__ = ["SPGOperators", "SPGOptions", "SPGPart", "support_sizes"]
