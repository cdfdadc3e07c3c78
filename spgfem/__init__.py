"""spgfem: Smoothed Particle Galerkin soil and scikit-fem solids for root-soil composites."""
__version__ = "0.1.0"
