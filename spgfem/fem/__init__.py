"""FEM solids (stem, branching roots) on scikit-fem elements: explicit updated-Lagrangian force
provider with erosion (:mod:`spgfem.fem.part`), Rayleigh stiffness damping β K of a part
(:mod:`spgfem.fem.damping`), kernels (:mod:`spgfem.fem.kernels`), reference
elements and lumped mass from scikit-fem (:mod:`spgfem.fem.elements`), shared-node interface checks
(:mod:`spgfem.fem.coupling`) and scikit-fem's static linear-elastic reference solve
(:mod:`spgfem.fem.static`)."""
from .part import FEMOptions, FEMPart, INVERTED_REASON
from .damping import StiffnessDamping

__all__ = ["FEMOptions", "FEMPart", "INVERTED_REASON", "StiffnessDamping"]
