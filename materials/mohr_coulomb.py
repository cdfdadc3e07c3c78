"""Mohr–Coulomb with dilatancy and tension cut-off (``mohr_coulomb``), principal-space return.

Card (MAT_173-style names, SI): RO (kg/m³), GMOD (Pa), RNU (−1 < ν < 0.5), PHI (rad, 0 ≤ φ < π/2),
CVAL (Pa, ≥ 0), PSI (rad, 0 ≤ ψ ≤ φ, dilatancy), TCUT (Pa, tension cut-off; default = apex c·cotφ,
i.e. off; 0 ≤ TCUT ≤ c·cotφ).

Yield surfaces in ordered principal stresses σ₁ ≥ σ₂ ≥ σ₃ (tension positive):

    F₁ = (σ₁ − σ₃) + (σ₁ + σ₃) sinφ − 2c cosφ              (main plane)
    F₂ = (σ₂ − σ₃) + (σ₂ + σ₃) sinφ − 2c cosφ              (edge σ₁ = σ₂: triaxial compression)
    F₃ = (σ₁ − σ₂) + (σ₁ + σ₂) sinφ − 2c cosφ              (edge σ₂ = σ₃: triaxial extension)
    T_k = σ_k − σ_t,  k = 1, 2, 3                          (Rankine tension cut-off)

Plastic potentials: the same planes with ψ in place of φ (non-associated when ψ < φ); the cut-off is
associated. Every surface is linear in the principal stresses and the elastic law is isotropic
(principal directions are kept), so for a set 𝒜 of active surfaces the return is exact and closed
form: σ = σ* − Σ_{k∈𝒜} Δλ_k D g_k with Σ_k (a_j·D g_k) Δλ_k = f_j(σ*) for j ∈ 𝒜, D = λ 1⊗1 + 2G I.
The active set is the first of the candidate list (main plane, cut-off, the two edges, cut-off
edge, plane + cut-off, corners, the cut-off apex, the Mohr–Coulomb apex) that satisfies the
Kuhn–Tucker conditions Δλ ≥ 0, all six f ≤ tol and the ordering σ₁ ≥ σ₂ ≥ σ₃. The Mohr–Coulomb apex
(σ₁ = σ₂ = σ₃ = c·cotφ) is the last resort when no planar candidate is admissible (possible with
ψ < φ). A point for which no candidate is admissible is flagged ``diag[:, 0] = 2`` (never silently
accepted).

Closed-form checks (VERIFICATION.md B3): UCS = 2c cosφ/(1 − sinφ); triaxial σ₁f = σ₃N_φ + 2c√N_φ
with N_φ = (1 + sinφ)/(1 − sinφ) (compressions as positive magnitudes); apex at mean stress c·cotφ.

History: ``eps_p`` = Σ √(2/3 Δe^p:Δe^p) (deviatoric effective plastic strain), ``epsv_p`` = Σ tr Δε^p
(plastic volumetric strain, dilation positive).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._tensor import from_principal, invariants, sym_eig3
from .elastic import jaumann_rotate
from .registry import MaterialCardError, MaterialModel, check_fields, register

INF = float("inf")
HALF_PI = 0.5 * math.pi
SQ3 = math.sqrt(3.0)
TWO_PI3 = 2.0 * math.pi / 3.0

# candidate active sets (surface ids: 0 F1, 1 F2, 2 F3, 3 T1, 4 T2, 5 T3; -1 = none)
_CANDIDATES = np.array([
    [0, -1, -1], [3, -1, -1], [0, 1, -1], [0, 2, -1], [3, 4, -1], [0, 3, -1],
    [0, 2, 3], [0, 3, 4], [0, 1, 3], [3, 4, 5], [0, 1, 2],
], dtype=np.int64)
N_CAND = _CANDIDATES.shape[0]
RETURN_TOL = 1e-10
"""Relative tolerance of the admissibility checks (f ≤ tol·scale, scale ~ |σ*| + c)."""


@njit(cache=True, inline="always")
def _surf(k, sp, ss, r_mc, tcut):
    """(a1, a2, a3, g1, g2, g3, r) of surface k: f = a·σ − r, potential gradient g."""
    if k == 0:
        return 1.0 + sp, 0.0, -(1.0 - sp), 1.0 + ss, 0.0, -(1.0 - ss), r_mc
    if k == 1:
        return 0.0, 1.0 + sp, -(1.0 - sp), 0.0, 1.0 + ss, -(1.0 - ss), r_mc
    if k == 2:
        return 1.0 + sp, -(1.0 - sp), 0.0, 1.0 + ss, -(1.0 - ss), 0.0, r_mc
    if k == 3:
        return 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, tcut
    if k == 4:
        return 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, tcut
    return 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, tcut


@njit(cache=True, inline="always")
def _ftrial(k, s1, s2, s3, sp, ss, r_mc, tcut):
    a1, a2, a3, g1, g2, g3, r = _surf(k, sp, ss, r_mc, tcut)
    return a1 * s1 + a2 * s2 + a3 * s3 - r


@njit(cache=True, inline="always")
def _adg(j, k, lam, G2, sp, ss, r_mc, tcut):
    """a_j · D g_k (1 on the diagonal and 0 off it for padding ids −1)."""
    if j < 0 or k < 0:
        return 1.0 if j == k else 0.0
    a1, a2, a3, _g1, _g2, _g3, _r = _surf(j, sp, ss, r_mc, tcut)
    _a1, _a2, _a3, g1, g2, g3, _r2 = _surf(k, sp, ss, r_mc, tcut)
    tg = lam * (g1 + g2 + g3)
    return a1 * (tg + G2 * g1) + a2 * (tg + G2 * g2) + a3 * (tg + G2 * g3)


@njit(cache=True)
def mc_return_principal(s1, s2, s3, lam, G, sp, ss, r_mc, tcut, tcut_on, apex):
    """Return of ordered principal trial stresses (s1 ≥ s2 ≥ s3).

    Returns (σ1, σ2, σ3, Δε^p_1, Δε^p_2, Δε^p_3, status, residual) with status 0 elastic,
    1 + candidate index for a planar/corner return, N_CAND + 1 for the apex, −1 not admissible.
    """
    G2 = 2.0 * G
    scale = abs(s1) + abs(s2) + abs(s3) + r_mc + 1.0
    tol = RETURN_TOL * scale
    fmax = _ftrial(0, s1, s2, s3, sp, ss, r_mc, tcut)
    if tcut_on:
        fmax = max(fmax, s1 - tcut)
    if fmax <= tol:
        return s1, s2, s3, 0.0, 0.0, 0.0, 0, fmax / scale
    best_viol = INF
    bs1 = s1
    bs2 = s2
    bs3 = s3
    be1 = 0.0
    be2 = 0.0
    be3 = 0.0
    for ic in range(N_CAND):
        j0 = _CANDIDATES[ic, 0]
        j1 = _CANDIDATES[ic, 1]
        j2 = _CANDIDATES[ic, 2]
        if not tcut_on and (j0 >= 3 or j1 >= 3 or j2 >= 3):
            continue
        m00 = _adg(j0, j0, lam, G2, sp, ss, r_mc, tcut)
        m01 = _adg(j0, j1, lam, G2, sp, ss, r_mc, tcut)
        m02 = _adg(j0, j2, lam, G2, sp, ss, r_mc, tcut)
        m10 = _adg(j1, j0, lam, G2, sp, ss, r_mc, tcut)
        m11 = _adg(j1, j1, lam, G2, sp, ss, r_mc, tcut)
        m12 = _adg(j1, j2, lam, G2, sp, ss, r_mc, tcut)
        m20 = _adg(j2, j0, lam, G2, sp, ss, r_mc, tcut)
        m21 = _adg(j2, j1, lam, G2, sp, ss, r_mc, tcut)
        m22 = _adg(j2, j2, lam, G2, sp, ss, r_mc, tcut)
        if j1 < 0 and j2 < 0:  # two padding rows: keep them independent (identity block)
            m12 = 0.0
            m21 = 0.0
        b0 = _ftrial(j0, s1, s2, s3, sp, ss, r_mc, tcut) if j0 >= 0 else 0.0
        b1 = _ftrial(j1, s1, s2, s3, sp, ss, r_mc, tcut) if j1 >= 0 else 0.0
        b2 = _ftrial(j2, s1, s2, s3, sp, ss, r_mc, tcut) if j2 >= 0 else 0.0
        det = (m00 * (m11 * m22 - m12 * m21) - m01 * (m10 * m22 - m12 * m20)
               + m02 * (m10 * m21 - m11 * m20))
        dnorm = abs(m00) * abs(m11) * abs(m22) + 1e-300
        if abs(det) <= 1e-12 * dnorm:
            continue  # dependent planes (e.g. Tresca apex)
        x0 = (b0 * (m11 * m22 - m12 * m21) - m01 * (b1 * m22 - m12 * b2) + m02 * (b1 * m21 - m11 * b2)) / det
        x1 = (m00 * (b1 * m22 - m12 * b2) - b0 * (m10 * m22 - m12 * m20) + m02 * (m10 * b2 - b1 * m20)) / det
        x2 = (m00 * (m11 * b2 - b1 * m21) - m01 * (m10 * b2 - b1 * m20) + b0 * (m10 * m21 - m11 * m20)) / det
        e1 = 0.0
        e2 = 0.0
        e3 = 0.0
        viol = 0.0
        for q in range(3):
            jq = j0 if q == 0 else (j1 if q == 1 else j2)
            xq = x0 if q == 0 else (x1 if q == 1 else x2)
            if jq < 0:
                continue
            if xq < 0.0:
                viol = max(viol, -xq * G2)
            _a1, _a2, _a3, g1, g2, g3, _r = _surf(jq, sp, ss, r_mc, tcut)
            e1 += xq * g1
            e2 += xq * g2
            e3 += xq * g3
        tv = lam * (e1 + e2 + e3)
        n1 = s1 - (tv + G2 * e1)
        n2 = s2 - (tv + G2 * e2)
        n3 = s3 - (tv + G2 * e3)
        for k in range(6):
            if k >= 3 and not tcut_on:
                break
            viol = max(viol, _ftrial(k, n1, n2, n3, sp, ss, r_mc, tcut))
        viol = max(viol, n2 - n1, n3 - n2)
        if viol <= tol:
            return n1, n2, n3, e1, e2, e3, ic + 1, viol / scale
        if viol < best_viol:
            best_viol = viol
            bs1, bs2, bs3, be1, be2, be3 = n1, n2, n3, e1, e2, e3
    # Mohr–Coulomb apex: hydrostatic c·cotφ (only reachable when the cut-off is off or at the apex)
    if sp > 0.0 and (not tcut_on or tcut >= apex * (1.0 - 1e-12)):
        K3 = 3.0 * lam + 2.0 * G  # 3K
        d1 = s1 - apex
        d2 = s2 - apex
        d3 = s3 - apex
        trd = d1 + d2 + d3
        e1 = d1 / G2 - lam * trd / (G2 * K3)
        e2 = d2 / G2 - lam * trd / (G2 * K3)
        e3 = d3 / G2 - lam * trd / (G2 * K3)
        if e1 + e2 + e3 >= -tol / G2:
            return apex, apex, apex, e1, e2, e3, N_CAND + 1, 0.0
    return bs1, bs2, bs3, be1, be2, be3, -1, best_viol / scale


@njit(parallel=True, cache=True)
def mohr_coulomb_kernel(stress, hist, deps, dspin, dt, params, diag):
    """params = [RO, K, G, sinφ, cosφ, c, sinψ, TCUT, tcut_on, apex = c·cotφ]."""
    K = params[1]
    G = params[2]
    sp = params[3]
    cp = params[4]
    c = params[5]
    ss = params[6]
    tcut = params[7]
    tcut_on = params[8] > 0.5
    apex = params[9]
    lam = K - 2.0 * G / 3.0
    r_mc = 2.0 * c * cp
    for i in prange(stress.shape[0]):
        jaumann_rotate(stress, i, dspin)
        tr = deps[i, 0] + deps[i, 1] + deps[i, 2]
        txx = stress[i, 0] + lam * tr + 2.0 * G * deps[i, 0]
        tyy = stress[i, 1] + lam * tr + 2.0 * G * deps[i, 1]
        tzz = stress[i, 2] + lam * tr + 2.0 * G * deps[i, 2]
        txy = stress[i, 3] + 2.0 * G * deps[i, 3]
        tyz = stress[i, 4] + 2.0 * G * deps[i, 4]
        tzx = stress[i, 5] + 2.0 * G * deps[i, 5]
        # cheap elastic check with the trigonometric principal values (Lode angle); the Jacobi
        # eigen-decomposition is only needed for a plastic step
        i1, j2, j3, _sx, _sy, _sz = invariants(txx, tyy, tzz, txy, tyz, tzx)
        m = i1 / 3.0
        if j2 > 0.0:
            c3 = 1.5 * SQ3 * j3 / (j2 * math.sqrt(j2))
            c3 = min(1.0, max(-1.0, c3))
            th = math.acos(c3) / 3.0
            rr = 2.0 * math.sqrt(j2 / 3.0)
            p1 = m + rr * math.cos(th)
            p3 = m + rr * math.cos(th + TWO_PI3)
        else:
            p1 = m
            p3 = m
        f_el = (1.0 + sp) * p1 - (1.0 - sp) * p3 - r_mc
        if tcut_on:
            f_el = max(f_el, p1 - tcut)
        scale_el = abs(p1) + abs(p3) + abs(m) + r_mc + 1.0
        if f_el <= -1e-8 * scale_el:
            status = 0
            res = f_el / scale_el
        else:
            e = sym_eig3(txx, tyy, tzz, txy, tyz, tzx)
            n1, n2, n3, e1, e2, e3, status, res = mc_return_principal(
                e[0], e[1], e[2], lam, G, sp, ss, r_mc, tcut, tcut_on, apex)
        if status == 0:
            stress[i, 0] = txx
            stress[i, 1] = tyy
            stress[i, 2] = tzz
            stress[i, 3] = txy
            stress[i, 4] = tyz
            stress[i, 5] = tzx
            diag[i, 0] = 0.0
            diag[i, 1] = 0.0
            diag[i, 2] = res
            continue
        sxx, syy, szz, sxy, syz, szx = from_principal(n1, n2, n3, e)
        stress[i, 0] = sxx
        stress[i, 1] = syy
        stress[i, 2] = szz
        stress[i, 3] = sxy
        stress[i, 4] = syz
        stress[i, 5] = szx
        ev = e1 + e2 + e3
        d1 = e1 - ev / 3.0
        d2 = e2 - ev / 3.0
        d3 = e3 - ev / 3.0
        hist[i, 0] += math.sqrt(2.0 / 3.0 * (d1 * d1 + d2 * d2 + d3 * d3))
        hist[i, 1] += ev
        diag[i, 0] = 1.0 if status > 0 else 2.0
        diag[i, 1] = float(status)
        diag[i, 2] = res


_FIELDS = {
    "RO": (0.0, INF, False, False),
    "GMOD": (0.0, INF, False, False),
    "RNU": (-1.0, 0.5, False, False),
    "PHI": (0.0, HALF_PI, True, False),
    "CVAL": (0.0, INF, True, False),
    "PSI": (0.0, HALF_PI, True, False),
    "TCUT": (0.0, INF, True, True),
}


def _apex(c: float, phi: float) -> float:
    return c / math.tan(phi) if phi > 0.0 else INF


def validate(card: dict) -> dict:
    card = dict(card)
    if "TCUT" in card and float(card["TCUT"]) == INF:
        card.pop("TCUT")  # a validated card of a φ = 0 material carries TCUT = inf (off)
    out = check_fields(card, "mohr_coulomb", _FIELDS, ("RO", "GMOD", "RNU", "PHI", "CVAL"), {"PSI": 0.0})
    if out["PSI"] > out["PHI"]:
        raise MaterialCardError(
            f"mohr_coulomb.PSI = {out['PSI']:g} is outside the allowed range [0, PHI = {out['PHI']:g}] "
            "(dilatancy above friction is not thermodynamically admissible)")
    apex = _apex(out["CVAL"], out["PHI"])
    if out["CVAL"] == 0.0 and out["PHI"] == 0.0:
        raise MaterialCardError("mohr_coulomb: CVAL = 0 and PHI = 0 leave no strength (give CVAL > 0 or PHI > 0)")
    if "TCUT" not in out:
        out["TCUT"] = apex
    elif out["TCUT"] > apex:
        raise MaterialCardError(
            f"mohr_coulomb.TCUT = {out['TCUT']:g} is outside the allowed range [0, c·cotφ = {apex:g}]")
    return out


def pack(card: dict) -> np.ndarray:
    c = validate(card)
    G = c["GMOD"]
    nu = c["RNU"]
    K = 2.0 * G * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu))
    apex = _apex(c["CVAL"], c["PHI"])
    tcut_on = 1.0 if c["TCUT"] < apex else 0.0
    tcut = c["TCUT"] if np.isfinite(c["TCUT"]) else 1e300
    return np.array([c["RO"], K, G, math.sin(c["PHI"]), math.cos(c["PHI"]), c["CVAL"],
                     math.sin(c["PSI"]), tcut, tcut_on, apex if np.isfinite(apex) else 1e300],
                    dtype=np.float64)


def _K(card):
    c = validate(card)
    return 2.0 * c["GMOD"] * (1.0 + c["RNU"]) / (3.0 * (1.0 - 2.0 * c["RNU"]))


MOHR_COULOMB = register(
    MaterialModel(
        name="mohr_coulomb",
        kernel=mohr_coulomb_kernel,
        history=("eps_p", "epsv_p"),
        validate=validate,
        pack=pack,
        density=lambda card: float(card["RO"]),
        bulk_modulus=_K,
        shear_modulus=lambda card: float(validate(card)["GMOD"]),
        description="Mohr–Coulomb, dilatancy PSI, tension cut-off TCUT; principal-space return with edges and apex",
        extras={"return_tol": RETURN_TOL},
    )
)
