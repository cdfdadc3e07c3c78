"""Rigid body material (``rigid``, after *MAT_020): no deformation, no stress.

Card: RO (kg/m³), E (Pa), PR — E and PR are used only for contact stiffness and time-step
estimates of the contacting parts (the blade: 65Mn steel, E = 196 GPa, ν = 0.3). The kernel leaves
the stress at zero; rigid parts are moved by the solver as bodies (not integrated by SPG or FEM).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .registry import MaterialModel, check_fields, register

INF = float("inf")


@njit(parallel=True, cache=True)
def rigid_kernel(stress, hist, deps, dspin, dt, params, diag):
    """params = [RO, K, G]; stress stays zero."""
    for i in prange(stress.shape[0]):
        for j in range(6):
            stress[i, j] = 0.0
        diag[i, 0] = 0.0
        diag[i, 1] = 0.0
        diag[i, 2] = 0.0


_FIELDS = {"RO": (0.0, INF, False, False), "E": (0.0, INF, False, False), "PR": (-1.0, 0.5, False, False)}


def validate(card: dict) -> dict:
    return check_fields(card, "rigid", _FIELDS, ("RO", "E", "PR"), {})


def _kg(card):
    c = validate(card)
    E, nu = c["E"], c["PR"]
    return E / (3.0 * (1.0 - 2.0 * nu)), E / (2.0 * (1.0 + nu))


def pack(card: dict) -> np.ndarray:
    c = validate(card)
    K, G = _kg(c)
    return np.array([c["RO"], K, G], dtype=np.float64)


RIGID = register(
    MaterialModel(
        name="rigid",
        kernel=rigid_kernel,
        history=(),
        validate=validate,
        pack=pack,
        density=lambda card: float(card["RO"]),
        bulk_modulus=lambda card: _kg(card)[0],
        shear_modulus=lambda card: _kg(card)[1],
        fem_ok=False,
        spg_ok=False,
        description="rigid body; E, PR for contact stiffness only",
        extras={"rigid": True},
    )
)
