"""J2 plasticity for the stubble: ``plastic_kinematic`` (after *MAT_003) and ``isotropic_plastic``
(after *MAT_012). Both integrate hypoelastically with the Jaumann rate (stress rotated first).

plastic_kinematic — stem (MATERIALS.md §3)
    Card: RO, E, PR, SIGY, ETAN (tangent modulus, 0 ≤ ETAN < E), BETA (0 kinematic … 1 isotropic),
    SRC, SRP (Cowper–Symonds; SRC = 0 or SRP = 0 → off), FS (effective plastic strain at erosion,
    0 = off; handled by :mod:`materials.erosion`).
        E_p = E·ETAN/(E − ETAN)                                    (plastic hardening modulus)
        σ_y = β_r (SIGY + BETA·E_p·ε̄p),  β_r = 1 + (ε̇/SRC)^{1/SRP}  (rate factor, ε̇ = √(2/3 ė:ė),
                                                                    ė = dev(Δε)/dt)
        α̇ = (1 − BETA)(2/3) E_p ε̇p                                 (back stress, deviatoric)
    Stress and back stress are both rotated with the Jaumann rate before the update.
    Radial return on ξ* = s* − α (ξ̄* = √(3/2 ξ*:ξ*)), exact for linear mixed hardening at the
    step's rate factor:
        Δε̄p = (ξ̄* − β_r(SIGY + BETA E_p ε̄p_n)) / (3G + (1 − BETA)E_p + β_r BETA E_p)
        s = s* − 3G Δε̄p ξ*/ξ̄*,   α += (1 − BETA) E_p Δε̄p ξ*/ξ̄*
    (with β_r = 1 this is the spec's Δε̄p = (σ̄* − σ_y)/(3G + E_p)).
    History: eps_p, alpha_xx, alpha_yy, alpha_zz, alpha_xy, alpha_yz, alpha_zx.

isotropic_plastic — branching roots (MATERIALS.md §4)
    Card: RO, G, SIGY, ETAN (= plastic hardening modulus E_p, as in LS-DYNA's *MAT_012 text and the
    paper's Table 4), BULK.
        p_{n+1} = p_n − BULK·tr Δε ;  σ_y = SIGY + ETAN·ε̄p ;  one-step radial return
        Δε̄p = (σ̄* − σ_y)/(3G + ETAN),  s = s*(1 − 3GΔε̄p/σ̄*).
    *MAT_012 has no failure field: erosion comes from :mod:`materials.erosion`.
    History: eps_p.

Diagnostics: diag = [plastic flag, 1 (iterations, the return is one step), |σ̄ − σ_y|/σ_y after return].
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .elastic import jaumann_rotate, jaumann_rotate_cols
from .registry import MaterialCardError, MaterialModel, check_fields, register

INF = float("inf")


@njit(parallel=True, cache=True)
def isotropic_plastic_kernel(stress, hist, deps, dspin, dt, params, diag):
    """params = [RO, BULK, G, SIGY, ETAN]."""
    K = params[1]
    G = params[2]
    sigy = params[3]
    Ep = params[4]
    for i in prange(stress.shape[0]):
        jaumann_rotate(stress, i, dspin)
        tr = deps[i, 0] + deps[i, 1] + deps[i, 2]
        m = (stress[i, 0] + stress[i, 1] + stress[i, 2]) / 3.0 + K * tr
        e3 = tr / 3.0
        sx = stress[i, 0] - (stress[i, 0] + stress[i, 1] + stress[i, 2]) / 3.0 + 2.0 * G * (deps[i, 0] - e3)
        sy = stress[i, 1] - (stress[i, 0] + stress[i, 1] + stress[i, 2]) / 3.0 + 2.0 * G * (deps[i, 1] - e3)
        sz = -sx - sy
        sxy = stress[i, 3] + 2.0 * G * deps[i, 3]
        syz = stress[i, 4] + 2.0 * G * deps[i, 4]
        szx = stress[i, 5] + 2.0 * G * deps[i, 5]
        seq = math.sqrt(1.5 * (sx * sx + sy * sy + sz * sz + 2.0 * (sxy * sxy + syz * syz + szx * szx)))
        sy_n = sigy + Ep * hist[i, 0]
        fac = 1.0
        if seq > sy_n:
            dep = (seq - sy_n) / (3.0 * G + Ep)
            fac = 1.0 - 3.0 * G * dep / seq
            hist[i, 0] += dep
            diag[i, 0] = 1.0
            diag[i, 1] = 1.0
            syld = sigy + Ep * hist[i, 0]
            diag[i, 2] = abs(seq * fac - syld) / syld
        else:
            diag[i, 0] = 0.0
            diag[i, 1] = 0.0
            diag[i, 2] = 0.0
        stress[i, 0] = m + fac * sx
        stress[i, 1] = m + fac * sy
        stress[i, 2] = m + fac * sz
        stress[i, 3] = fac * sxy
        stress[i, 4] = fac * syz
        stress[i, 5] = fac * szx


@njit(parallel=True, cache=True)
def plastic_kinematic_kernel(stress, hist, deps, dspin, dt, params, diag):
    """params = [RO, K, G, SIGY, E_p, BETA, SRC, SRP]."""
    K = params[1]
    G = params[2]
    sigy = params[3]
    Ep = params[4]
    beta = params[5]
    src = params[6]
    srp = params[7]
    rate_on = src > 0.0 and srp > 0.0 and dt > 0.0
    for i in prange(stress.shape[0]):
        jaumann_rotate(stress, i, dspin)
        jaumann_rotate_cols(hist, i, 1, dspin)  # the back stress is objective too
        tr = deps[i, 0] + deps[i, 1] + deps[i, 2]
        e3 = tr / 3.0
        ex = deps[i, 0] - e3
        ey = deps[i, 1] - e3
        ez = deps[i, 2] - e3
        m0 = (stress[i, 0] + stress[i, 1] + stress[i, 2]) / 3.0
        m = m0 + K * tr
        sx = stress[i, 0] - m0 + 2.0 * G * ex
        sy = stress[i, 1] - m0 + 2.0 * G * ey
        sz = stress[i, 2] - m0 + 2.0 * G * ez
        sxy = stress[i, 3] + 2.0 * G * deps[i, 3]
        syz = stress[i, 4] + 2.0 * G * deps[i, 4]
        szx = stress[i, 5] + 2.0 * G * deps[i, 5]
        # relative stress ξ* = s* − α
        xx = sx - hist[i, 1]
        xy_ = sy - hist[i, 2]
        xz = sz - hist[i, 3]
        xxy = sxy - hist[i, 4]
        xyz = syz - hist[i, 5]
        xzx = szx - hist[i, 6]
        xeq = math.sqrt(1.5 * (xx * xx + xy_ * xy_ + xz * xz + 2.0 * (xxy * xxy + xyz * xyz + xzx * xzx)))
        br = 1.0
        if rate_on:
            edot = math.sqrt(2.0 / 3.0 * (ex * ex + ey * ey + ez * ez + 2.0 * (deps[i, 3] ** 2 + deps[i, 4] ** 2
                                                                          + deps[i, 5] ** 2))) / dt
            br = 1.0 + (edot / src) ** (1.0 / srp)
        syn = br * (sigy + beta * Ep * hist[i, 0])
        if xeq > syn:
            dep = (xeq - syn) / (3.0 * G + (1.0 - beta) * Ep + br * beta * Ep)
            r = dep / xeq
            sx -= 3.0 * G * r * xx
            sy -= 3.0 * G * r * xy_
            sz -= 3.0 * G * r * xz
            sxy -= 3.0 * G * r * xxy
            syz -= 3.0 * G * r * xyz
            szx -= 3.0 * G * r * xzx
            ak = (1.0 - beta) * Ep * r
            hist[i, 1] += ak * xx
            hist[i, 2] += ak * xy_
            hist[i, 3] += ak * xz
            hist[i, 4] += ak * xxy
            hist[i, 5] += ak * xyz
            hist[i, 6] += ak * xzx
            hist[i, 0] += dep
            diag[i, 0] = 1.0
            diag[i, 1] = 1.0
            # residual of the consistency condition after return
            xeq_n = xeq - (3.0 * G + (1.0 - beta) * Ep) * dep
            syld = br * (sigy + beta * Ep * hist[i, 0])
            diag[i, 2] = abs(xeq_n - syld) / syld
        else:
            diag[i, 0] = 0.0
            diag[i, 1] = 0.0
            diag[i, 2] = 0.0
        stress[i, 0] = m + sx
        stress[i, 1] = m + sy
        stress[i, 2] = m + sz
        stress[i, 3] = sxy
        stress[i, 4] = syz
        stress[i, 5] = szx


# ---------------------------------------------------------------- plastic_kinematic card
_PK_FIELDS = {
    "RO": (0.0, INF, False, False),
    "E": (0.0, INF, False, False),
    "PR": (-1.0, 0.5, False, False),
    "SIGY": (0.0, INF, False, False),
    "ETAN": (0.0, INF, True, False),
    "BETA": (0.0, 1.0, True, True),
    "SRC": (0.0, INF, True, False),
    "SRP": (0.0, INF, True, False),
    "FS": (0.0, INF, True, False),
}


def validate_pk(card: dict) -> dict:
    out = check_fields(card, "plastic_kinematic", _PK_FIELDS, ("RO", "E", "PR", "SIGY"),
                       {"ETAN": 0.0, "BETA": 0.0, "SRC": 0.0, "SRP": 0.0, "FS": 0.0})
    if out["ETAN"] >= out["E"]:
        raise MaterialCardError(
            f"plastic_kinematic.ETAN = {out['ETAN']:g} is outside the allowed range [0, E = {out['E']:g})")
    return out


def pk_moduli(c: dict) -> tuple[float, float, float]:
    """(K, G, E_p) of a validated plastic_kinematic card."""
    E, nu = c["E"], c["PR"]
    return E / (3.0 * (1.0 - 2.0 * nu)), E / (2.0 * (1.0 + nu)), E * c["ETAN"] / (E - c["ETAN"])


def pack_pk(card: dict) -> np.ndarray:
    c = validate_pk(card)
    K, G, Ep = pk_moduli(c)
    return np.array([c["RO"], K, G, c["SIGY"], Ep, c["BETA"], c["SRC"], c["SRP"]], dtype=np.float64)


PLASTIC_KINEMATIC = register(
    MaterialModel(
        name="plastic_kinematic",
        kernel=plastic_kinematic_kernel,
        history=("eps_p", "alpha_xx", "alpha_yy", "alpha_zz", "alpha_xy", "alpha_yz", "alpha_zx"),
        validate=validate_pk,
        pack=pack_pk,
        density=lambda card: float(card["RO"]),
        bulk_modulus=lambda card: pk_moduli(validate_pk(card))[0],
        shear_modulus=lambda card: pk_moduli(validate_pk(card))[1],
        description="*MAT_003-like mixed hardening J2 plasticity, Cowper–Symonds rate factor, FS erosion",
        extras={"failure_plastic_strain_field": "FS"},
    )
)

# ---------------------------------------------------------------- isotropic_plastic card
_IP_FIELDS = {
    "RO": (0.0, INF, False, False),
    "G": (0.0, INF, False, False),
    "SIGY": (0.0, INF, False, False),
    "ETAN": (0.0, INF, True, False),
    "BULK": (0.0, INF, False, False),
}


def validate_ip(card: dict) -> dict:
    return check_fields(card, "isotropic_plastic", _IP_FIELDS, ("RO", "G", "SIGY", "BULK"), {"ETAN": 0.0})


def pack_ip(card: dict) -> np.ndarray:
    c = validate_ip(card)
    return np.array([c["RO"], c["BULK"], c["G"], c["SIGY"], c["ETAN"]], dtype=np.float64)


ISOTROPIC_PLASTIC = register(
    MaterialModel(
        name="isotropic_plastic",
        kernel=isotropic_plastic_kernel,
        history=("eps_p",),
        validate=validate_ip,
        pack=pack_ip,
        density=lambda card: float(card["RO"]),
        bulk_modulus=lambda card: float(validate_ip(card)["BULK"]),
        shear_modulus=lambda card: float(validate_ip(card)["G"]),
        description="*MAT_012-like isotropic J2 plasticity, ETAN = plastic hardening modulus, pressure from BULK",
    )
)
