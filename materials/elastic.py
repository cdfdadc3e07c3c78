"""Linear isotropic elasticity (``elastic``), hypoelastic with the Jaumann rate.

σ_{n+1} = R(σ_n) + λ tr(Δε) 1 + 2G Δε,   R(σ) = σ + Ωσ − σΩ   (objective rotation, Ω = W·dt)

Card: RO (kg/m³) and either E, PR or K, G (Pa).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .registry import MaterialCardError, MaterialModel, check_fields, register

INF = float("inf")


@njit(cache=True, inline="always")
def jaumann_rotate(s, i, w):
    """Rotate stress row ``s[i]`` in place by σ ← σ + Ωσ − σΩ with Ω = [[0, a, -c], [-a, 0, b], [c, -b, 0]].

    ``w[i] = (Ω_xy, Ω_yz, Ω_zx)`` so Ω_xy = a, Ω_yz = b, Ω_zx = c.
    """
    a = w[i, 0]
    b = w[i, 1]
    c = w[i, 2]
    sxx = s[i, 0]
    syy = s[i, 1]
    szz = s[i, 2]
    sxy = s[i, 3]
    syz = s[i, 4]
    szx = s[i, 5]
    # (Ωσ − σΩ) = Ωσ + (Ωσ)^T since σ symmetric and Ω skew
    # Ω rows: [0, a, -c], [-a, 0, b], [c, -b, 0]
    os_xx = a * sxy - c * szx
    os_yy = -a * sxy + b * syz
    os_zz = c * szx - b * syz
    os_xy = a * syy - c * syz          # (Ωσ)_xy
    os_yx = -a * sxx + b * szx         # (Ωσ)_yx
    os_yz = -a * szx + b * szz         # (Ωσ)_yz
    os_zy = c * sxy - b * syy          # (Ωσ)_zy
    os_zx = c * sxx - b * sxy          # (Ωσ)_zx
    os_xz = a * syz - c * szz          # (Ωσ)_xz
    s[i, 0] = sxx + 2.0 * os_xx
    s[i, 1] = syy + 2.0 * os_yy
    s[i, 2] = szz + 2.0 * os_zz
    s[i, 3] = sxy + os_xy + os_yx
    s[i, 4] = syz + os_yz + os_zy
    s[i, 5] = szx + os_zx + os_xz


@njit(cache=True, inline="always")
def jaumann_rotate_cols(s, i, j0, w):
    """As :func:`jaumann_rotate` for the symmetric tensor stored in columns j0 … j0+5 of row i
    (e.g. a back stress kept in the history array)."""
    a = w[i, 0]
    b = w[i, 1]
    c = w[i, 2]
    sxx = s[i, j0]
    syy = s[i, j0 + 1]
    szz = s[i, j0 + 2]
    sxy = s[i, j0 + 3]
    syz = s[i, j0 + 4]
    szx = s[i, j0 + 5]
    s[i, j0] = sxx + 2.0 * (a * sxy - c * szx)
    s[i, j0 + 1] = syy + 2.0 * (-a * sxy + b * syz)
    s[i, j0 + 2] = szz + 2.0 * (c * szx - b * syz)
    s[i, j0 + 3] = sxy + (a * syy - c * syz) + (-a * sxx + b * szx)
    s[i, j0 + 4] = syz + (-a * szx + b * szz) + (c * sxy - b * syy)
    s[i, j0 + 5] = szx + (c * sxx - b * sxy) + (a * syz - c * szz)


@njit(parallel=True, cache=True)
def elastic_kernel(stress, hist, deps, dspin, dt, params, diag):
    """params = [RO, K, G]."""
    K = params[1]
    G = params[2]
    lam = K - 2.0 * G / 3.0
    for i in prange(stress.shape[0]):
        jaumann_rotate(stress, i, dspin)
        tr = deps[i, 0] + deps[i, 1] + deps[i, 2]
        stress[i, 0] += lam * tr + 2.0 * G * deps[i, 0]
        stress[i, 1] += lam * tr + 2.0 * G * deps[i, 1]
        stress[i, 2] += lam * tr + 2.0 * G * deps[i, 2]
        stress[i, 3] += 2.0 * G * deps[i, 3]
        stress[i, 4] += 2.0 * G * deps[i, 4]
        stress[i, 5] += 2.0 * G * deps[i, 5]
        diag[i, 0] = 0.0
        diag[i, 1] = 0.0
        diag[i, 2] = 0.0


_ELASTIC_FIELDS = {
    "RO": (0.0, INF, False, False),
    "E": (0.0, INF, False, False),
    "PR": (-1.0, 0.5, False, False),
    "K": (0.0, INF, False, False),
    "G": (0.0, INF, False, False),
}


def moduli_from_card(card: dict, model: str) -> tuple[float, float]:
    """(K, G) from E, PR or K, G; refuses a card that gives both pairs or neither."""
    has_e = "E" in card or "PR" in card
    has_k = "K" in card or "G" in card
    if has_e and has_k:
        raise MaterialCardError(f"{model}: give either E and PR or K and G, not both")
    if has_e:
        if "E" not in card or "PR" not in card:
            raise MaterialCardError(f"{model}: E and PR must be given together")
        E, nu = float(card["E"]), float(card["PR"])
        return E / (3.0 * (1.0 - 2.0 * nu)), E / (2.0 * (1.0 + nu))
    if has_k:
        if "K" not in card or "G" not in card:
            raise MaterialCardError(f"{model}: K and G must be given together")
        return float(card["K"]), float(card["G"])
    raise MaterialCardError(f"{model}: elastic constants missing (give E and PR, or K and G)")


def validate_elastic(card: dict) -> dict:
    out = check_fields(card, "elastic", _ELASTIC_FIELDS, ("RO",), {})
    K, G = moduli_from_card(out, "elastic")
    out["K"], out["G"] = K, G
    out.pop("E", None)
    out.pop("PR", None)
    return out


def pack_elastic(card: dict) -> np.ndarray:
    c = validate_elastic(card)
    return np.array([c["RO"], c["K"], c["G"]], dtype=np.float64)


ELASTIC = register(
    MaterialModel(
        name="elastic",
        kernel=elastic_kernel,
        history=(),
        validate=validate_elastic,
        pack=pack_elastic,
        density=lambda card: float(card["RO"]),
        bulk_modulus=lambda card: moduli_from_card(card, "elastic")[0],
        shear_modulus=lambda card: moduli_from_card(card, "elastic")[1],
        description="linear isotropic hypoelastic, Jaumann rate",
    )
)
