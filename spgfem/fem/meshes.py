"""Small gmsh meshes of FEM verification solids (a straight root = a cylinder), as plain arrays.

Not the stubble geometry (that is :mod:`geometry`); these are the test specimens of the C cases.
"""
from __future__ import annotations

import numpy as np


def cylinder_tets(radius: float, length: float, h: float, axis: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(nodes (n, 3) m, tets (n_el, 4)) of a solid cylinder along ``axis`` from 0 to ``length``,
    meshed by gmsh (OCC cylinder, target size ``h``), positively oriented, unused nodes removed."""
    import gmsh

    if not (radius > 0 and length > 0 and h > 0):
        raise ValueError(f"cylinder_tets: radius, length, h must be positive, got {radius}, {length}, {h}")
    init = not gmsh.isInitialized()
    if init:
        gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("fem_cylinder")
    try:
        d = [0.0, 0.0, 0.0]
        d[axis] = length
        gmsh.model.occ.addCylinder(0, 0, 0, *d, radius)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMin", h)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.model.mesh.generate(3)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        et, _, en = gmsh.model.mesh.getElements(3)
    finally:
        gmsh.model.remove()
        if init:
            gmsh.finalize()
    X = coords.reshape(-1, 3)
    tets = None
    for t, conn in zip(et, en):
        if t == 4:
            tets = conn.reshape(-1, 4)
    order = np.argsort(tags)
    idx = np.searchsorted(tags[order], tets)
    tets = order[idx]
    used, inv = np.unique(tets, return_inverse=True)
    X = X[used]
    tets = inv.reshape(-1, 4).astype(np.int64)
    a, b, c = (X[tets[:, k]] - X[tets[:, 0]] for k in (1, 2, 3))
    vol = np.einsum("ij,ij->i", a, np.cross(b, c))
    flip = vol < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    return np.ascontiguousarray(X), np.ascontiguousarray(tets)
