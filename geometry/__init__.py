"""gmsh/OpenCASCADE geometry of the in-situ shear test; plain numpy arrays out (no gmsh objects).

- :mod:`geometry.traits` — stubble traits table (primary paper Table 4, packaged default), validation
- :mod:`geometry.stubble` — stem + curved, tapered branching roots (centrelines, radii), in SI
- :mod:`geometry.circumference` — effective circumference C(z), C_e = C·d_b1/D (Eq. 8, Fig. 16)
- :mod:`geometry.mesh` — composite / soil-only mesh (conformal interface, outer soil), cache, quality
- :mod:`geometry.blade` — blade and user tools: closed surface mesh + signed distance field

This package imports neither ``spgfem`` nor ``materials``.
"""
