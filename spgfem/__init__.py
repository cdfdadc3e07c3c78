"""spgfem: Smoothed Particle Galerkin soil and scikit-fem solids for root-soil composites."""
import os as _os

# numba's OpenMP layer spins while waiting by default; on a shared or oversubscribed machine the
# short parallel regions of a time step then collapse (measured by the SPG core: a 100k-particle
# copy took 4–15 ms instead of 0.2 ms at load ≈ 3 on 2 cores). PASSIVE is only a default (an
# explicit OMP_WAIT_POLICY wins) and must be set before the first parallel numba call.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
