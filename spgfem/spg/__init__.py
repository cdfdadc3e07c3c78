"""Smoothed Particle Galerkin soil core (SPG.md): particles from a mesh, linked-cell neighbour
search, RK shape functions (S, G as CSR), direct nodal integration with the displacement-smoothing
stabilisation, VCI, Lagrangian/updated reference, bond failure, and the SPG force provider."""
from .operators import SPGOperators, support_sizes
from .options import SPGOptions
from .part import SPGPart

__all__ = ["SPGOperators", "SPGOptions", "SPGPart", "support_sizes"]
