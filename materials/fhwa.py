"""FHWA-style soil (``fhwa_soil``), after LS-DYNA *MAT_147 / MAT_FHWA_SOIL (MATERIALS.md §1).

Sources: B.A. Lewis, "Manual for LS-DYNA Soil Material Model 147", FHWA-HRT-04-095 (2004); the
primary paper (maize root–soil FEM–SPG), eq. (4)–(5), Tables 1 and 3.

Card (LS-DYNA names, SI): RO, SPGRAV, RHOWAT (default 1000 — LS-DYNA's 1.0 is for g/cm³ decks), VN,
GAMMAR, INTRMX, K, G, PHIMAX (rad), AHYP (Pa), COH (Pa), ECCEN, AN, ET, MCONT, PWD1, PWKSK, PWD2,
PHIRES (rad), DINT, VDFM (J/m²), DAMLEV, EPSMAX; and our LCHAR (m, element/particle length, needed
by the damage placeholder only).

Yield surface — eq. (4), (5) of the paper (P = −tr σ/3, compression positive):

    F = −P sinφ + √( J₂ K(θ)² + AHYP² sin²φ ) − c cosφ
    K(θ) = [4(1−e²)cos²θ + (2e−1)²] / [2(1−e²)cosθ + (2e−1)√(4(1−e²)cos²θ + 5e² − 4e)],  e = ECCEN
    cos 3θ = (3√3/2) J₃ / J₂^{3/2},  θ ∈ [0, π/3];  K(π/3) = 1 (compression), K(0) = 1/e (extension)

Gradient (associated flow), R = √(J₂K² + A²sin²φ), t = s·s − (2/3)J₂ 1, K′ = dK/dθ:

    ∂F/∂σ = (sinφ/3) 1 + [K²/(2R) + (3√3/4) K K′ J₃/(R sin3θ J₂^{3/2})] s − [(√3/2) K K′/(R sin3θ √J₂)] t

evaluated with θ clamped to [δ, π/3 − δ], δ = 1e-6, and without the θ terms when J₂ ≈ 0.
Note: the paper's eq. (4) as printed puts "− c cosφ" inside the square root; that is a typesetting
slip (J₂K² and A²sin²φ are Pa², c cosφ is Pa: the printed form is dimensionally wrong). We use
the form above (MATERIALS.md §1, the MAT_147 surface), which also reproduces the B2 peaks.

Return: cutting-plane iterations (Ortiz–Simo), Δλ = F/(n:C:n + H), σ ← σ − Δλ C:n, at most INTRMX.
Converged when F ≤ RETURN_TOL·(c + |P| sinφ); otherwise the point is flagged diag[:, 0] = 2 (count
with :func:`materials.registry.count_unconverged`; never silently accepted). A trial stress beyond
the apex (hydrostatic tension, or a cutting-plane step that reverses the deviator) returns to the
apex P_apex = AHYP − c·cotφ (σ = −P_apex 1).

**placeholder** laws (the FHWA report's equations were not readable to us; these follow the
parameters' documented meaning and are NOT the FHWA equations):

* Friction hardening (AN, ET): φ₀ = AN·PHIMAX (AN = 0 or 1: no hardening, φ = PHIMAX);
  dφ = ET (PHIMAX − φ)/(PHIMAX − φ₀) dε̄p, integrated exactly:
  φ(ε̄p) = PHIMAX − (PHIMAX − φ₀) exp(−ET ε̄p/(PHIMAX − φ₀)).
* Damage (DINT, VDFM, DAMLEV, PHIRES, EPSMAX, LCHAR): ξ = plastic volumetric strain (dilation),
  D = clip((ξ − DINT)/(α − DINT), 0, 1), non-decreasing, with α = DINT + 2·VDFM/(COH·LCHAR)
  (linear softening dissipating VDFM per unit area over the length LCHAR); c ← (1 − D)c,
  tanφ ← (1 − D)tanφ with φ ≥ min(PHIRES, φ). DINT = 0 disables damage. Erosion at D ≥ DAMLEV or
  max principal strain ≥ EPSMAX is done by :mod:`materials.erosion`.
* Rate effects (VN, GAMMAR): Duvaut–Lions σ = σ_inv + (σ* − σ_inv)·(η/Δt)/(1 + η/Δt) with the
  fluidity η = GAMMAR (seconds, constant); VN is accepted and stored but not used — the FHWA
  fluidity function is open. GAMMAR = 0 (the paper) gives the inviscid return exactly.
* Moisture: the air-void strain ε_air = 1 − ρ/(ρ_w(1 + w))·(w + 1/SPGRAV), w = MCONT, is computed
  (:func:`air_void_strain`) but the pore-water law is not implemented: PWD1, PWKSK, PWD2 must be 0
  (the paper's values), any other value is refused with an error. Note: the paper's inner soil
  (RO = 2640 = 1000·SPGRAV, w = 0.2134) gives ε_air = −0.288 < 0 — a bulk density equal to the
  particle density leaves no room for water or air; harmless with pore water off.

History: eps_p (√(2/3) ∫|dev Δε^p|), epsv_p (∫ tr Δε^p), damage (D).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._tensor import invariants
from .elastic import jaumann_rotate
from .registry import MaterialCardError, MaterialModel, check_fields, register

INF = float("inf")
RETURN_TOL = 1e-8
"""Relative tolerance of the return: F ≤ RETURN_TOL·(c + |P| sinφ)."""
THETA_DELTA = 1e-6
SQ3 = math.sqrt(3.0)
SQ23 = math.sqrt(2.0 / 3.0)
PI3 = math.pi / 3.0

# params layout
(P_RO, P_K, P_G, P_PHIMAX, P_AHYP, P_COH, P_E, P_PHI0, P_ET, P_DINT, P_ALPHA, P_PHIRES, P_INTRMX,
 P_ETA, P_HARD, P_DAMAGE) = range(16)
N_PARAMS = 16


@njit(cache=True, inline="always")
def k_theta(theta, e):
    """(K(θ), dK/dθ) of eq. (5)."""
    q1 = 1.0 - e * e
    q2 = 2.0 * e - 1.0
    u = math.cos(theta)
    root = math.sqrt(4.0 * q1 * u * u + 5.0 * e * e - 4.0 * e)
    a = 4.0 * q1 * u * u + q2 * q2
    b = 2.0 * q1 * u + q2 * root
    da = 8.0 * q1 * u
    db = 2.0 * q1 + q2 * 4.0 * q1 * u / root
    K = a / b
    dK_du = (da * b - a * db) / (b * b)
    return K, -math.sin(theta) * dK_du


@njit(cache=True, inline="always")
def lode_theta(j2, j3):
    """θ ∈ [0, π/3] from cos3θ = (3√3/2) J₃/J₂^{3/2} (J₂ > 0)."""
    c3 = 1.5 * SQ3 * j3 / (j2 * math.sqrt(j2))
    if c3 > 1.0:
        c3 = 1.0
    elif c3 < -1.0:
        c3 = -1.0
    return math.acos(c3) / 3.0


@njit(cache=True, inline="always")
def yield_value(i1, j2, j3, sphi, cphi, c, A, e):
    """F of eq. (4) and R = √(J₂K² + A²sin²φ)."""
    if j2 > 0.0:
        K, _dK = k_theta(lode_theta(j2, j3), e)
    else:
        K = 1.0
    P = -i1 / 3.0
    R = math.sqrt(j2 * K * K + A * A * sphi * sphi)
    return -P * sphi + R - c * cphi, R


@njit(cache=True)
def yield_function(sig, sphi, cphi, c, A, e):
    """F for a Voigt stress tuple/array (tests, B1)."""
    i1, j2, j3, _sx, _sy, _sz = invariants(sig[0], sig[1], sig[2], sig[3], sig[4], sig[5])
    return yield_value(i1, j2, j3, sphi, cphi, c, A, e)[0]


@njit(cache=True, inline="always")
def surface(i1, j2, j3, sphi, cphi, c, A, e):
    """F of eq. (4) with the Lode quantities the gradient reuses: (F, R, K, K′, θ, cos3θ)."""
    if j2 > 0.0:
        c3 = 1.5 * SQ3 * j3 / (j2 * math.sqrt(j2))
        if c3 > 1.0:
            c3 = 1.0
        elif c3 < -1.0:
            c3 = -1.0
        th = math.acos(c3) / 3.0
        K, dK = k_theta(th, e)
    else:
        c3 = 0.0
        th = PI3 / 2.0
        K = 1.0
        dK = 0.0
    R = math.sqrt(j2 * K * K + A * A * sphi * sphi)
    return i1 / 3.0 * sphi + R - c * cphi, R, K, dK, th, c3


@njit(cache=True, inline="always")
def gradient_inv(sx, sy, sz, xy, yz, zx, j2, j3, th, c3, K, dK, R, sphi, A, e, j2tiny):
    """∂F/∂σ (tensor components, Voigt order) from the deviator s and the Lode quantities of
    :func:`surface` — the gradient formula of the module docstring, θ clamped to [δ, π/3 − δ],
    θ terms dropped when J₂ ≈ 0."""
    a3 = sphi / 3.0
    if j2 <= j2tiny:
        R0 = math.sqrt(j2 + A * A * sphi * sphi)
        cs = 0.5 / R0 if R0 > 0.0 else 0.0
        return a3 + cs * sx, a3 + cs * sy, a3 + cs * sz, cs * xy, cs * yz, cs * zx
    if th < THETA_DELTA or th > PI3 - THETA_DELTA:
        th = THETA_DELTA if th < THETA_DELTA else PI3 - THETA_DELTA
        K, dK = k_theta(th, e)
        R = math.sqrt(j2 * K * K + A * A * sphi * sphi)
        s3 = math.sin(3.0 * th)
    else:
        s3 = math.sqrt(1.0 - c3 * c3)  # sin 3θ ≥ 0 for 3θ ∈ [0, π]
    sj2 = math.sqrt(j2)
    cs = K * K / (2.0 * R) + 0.75 * SQ3 * K * dK * j3 / (R * s3 * j2 * sj2)
    ct = -0.5 * SQ3 * K * dK / (R * s3 * sj2)
    tj = 2.0 / 3.0 * j2
    txx = sx * sx + xy * xy + zx * zx - tj
    tyy = xy * xy + sy * sy + yz * yz - tj
    tzz = zx * zx + yz * yz + sz * sz - tj
    txy = sx * xy + xy * sy + zx * yz
    tyz = xy * zx + sy * yz + yz * sz
    tzx = sx * zx + xy * yz + zx * sz
    return (a3 + cs * sx + ct * txx, a3 + cs * sy + ct * tyy, a3 + cs * sz + ct * tzz,
            cs * xy + ct * txy, cs * yz + ct * tyz, cs * zx + ct * tzx)


@njit(cache=True, inline="always")
def strength(eps_p, D, params):
    """(φ, c) after the placeholder hardening and damage laws (module docstring)."""
    phimax = params[P_PHIMAX]
    phi = phimax
    if params[P_HARD] > 0.5:
        phi0 = params[P_PHI0]
        phi = phimax - (phimax - phi0) * math.exp(-params[P_ET] * eps_p / (phimax - phi0))
    c = params[P_COH]
    if D > 0.0:
        floor = min(params[P_PHIRES], phi)
        phi = max(math.atan((1.0 - D) * math.tan(phi)), floor)
        c = (1.0 - D) * c
    return phi, c


@njit(cache=True, inline="always")
def _dphi_deps(eps_p, params):
    if params[P_HARD] < 0.5:
        return 0.0
    phimax = params[P_PHIMAX]
    phi0 = params[P_PHI0]
    return params[P_ET] * math.exp(-params[P_ET] * eps_p / (phimax - phi0))


@njit(cache=True, inline="always")
def _damage(xi, D_old, params):
    if params[P_DAMAGE] < 0.5:
        return 0.0
    dint = params[P_DINT]
    D = (xi - dint) / (params[P_ALPHA] - dint)
    if D < 0.0:
        D = 0.0
    elif D > 1.0:
        D = 1.0
    return max(D, D_old)


@njit(parallel=True, cache=True)
def fhwa_kernel(stress, hist, deps, dspin, dt, params, diag):
    """params: see ``P_*`` layout; hist = [eps_p, epsv_p, damage]."""
    K = params[P_K]
    G = params[P_G]
    lam = K - 2.0 * G / 3.0
    A = params[P_AHYP]
    e = params[P_E]
    intrmx = int(params[P_INTRMX])
    eta = params[P_ETA]
    visc = 0.0
    if eta > 0.0 and dt > 0.0:
        visc = (eta / dt) / (1.0 + eta / dt)
    for i in prange(stress.shape[0]):
        jaumann_rotate(stress, i, dspin)
        tr = deps[i, 0] + deps[i, 1] + deps[i, 2]
        txx = stress[i, 0] + lam * tr + 2.0 * G * deps[i, 0]
        tyy = stress[i, 1] + lam * tr + 2.0 * G * deps[i, 1]
        tzz = stress[i, 2] + lam * tr + 2.0 * G * deps[i, 2]
        txy = stress[i, 3] + 2.0 * G * deps[i, 3]
        tyz = stress[i, 4] + 2.0 * G * deps[i, 4]
        tzx = stress[i, 5] + 2.0 * G * deps[i, 5]
        eps_p = hist[i, 0]
        epsv = hist[i, 1]
        D = hist[i, 2]
        phi, c = strength(eps_p, D, params)
        sphi = math.sin(phi)
        cphi = math.cos(phi)
        i1, j2, j3, sx, sy, sz = invariants(txx, tyy, tzz, txy, tyz, tzx)
        F, R, Kt, dKt, th, c3 = surface(i1, j2, j3, sphi, cphi, c, A, e)
        scale = c + abs(i1 / 3.0) * sphi + 1e-30
        if F <= RETURN_TOL * scale:
            stress[i, 0] = txx
            stress[i, 1] = tyy
            stress[i, 2] = tzz
            stress[i, 3] = txy
            stress[i, 4] = tyz
            stress[i, 5] = tzx
            diag[i, 0] = 0.0
            diag[i, 1] = 0.0
            diag[i, 2] = F / scale
            continue
        xx, yy, zz, xy, yz, zx = txx, tyy, tzz, txy, tyz, tzx
        j2tiny = 1e-24 * scale * scale
        it = 0
        converged = False
        apex = j2 <= j2tiny
        while not apex and it < intrmx:
            nxx, nyy, nzz, nxy, nyz, nzx = gradient_inv(sx, sy, sz, xy, yz, zx, j2, j3, th, c3, Kt, dKt, R,
                                                         sphi, A, e, j2tiny)
            trn = nxx + nyy + nzz
            m = trn / 3.0
            dxx = nxx - m
            dyy = nyy - m
            dzz = nzz - m
            ndev = math.sqrt(dxx * dxx + dyy * dyy + dzz * dzz + 2.0 * (nxy * nxy + nyz * nyz + nzx * nzx))
            nCn = lam * trn * trn + 2.0 * G * (nxx * nxx + nyy * nyy + nzz * nzz
                                                + 2.0 * (nxy * nxy + nyz * nyz + nzx * nzx))
            H = 0.0
            dphi = _dphi_deps(eps_p, params)
            if dphi > 0.0:
                P = -(xx + yy + zz) / 3.0
                dFdphi = -P * cphi + A * A * sphi * cphi / R + c * math.sin(phi)
                H = -dFdphi * dphi * SQ23 * ndev
            if params[P_DAMAGE] > 0.5 and D < 1.0:
                # softening by damage, consistent in the cutting-plane denominator:
                # dF/dD = COH cosφ + ∂F/∂φ dφ/dD,  dD/dλ = tr n /(α − DINT) while ξ ∈ (DINT, α)
                dint = params[P_DINT]
                span = params[P_ALPHA] - dint
                # growing damage: ξ beyond the value that set the step's initial D (ξ only grows)
                if epsv > dint and epsv - dint >= (hist[i, 2] - 1e-9) * span:
                    P = -(xx + yy + zz) / 3.0
                    dFdphi = -P * cphi + A * A * sphi * cphi / R + c * math.sin(phi)
                    phi_h, _c0 = strength(eps_p, 0.0, params)
                    th = math.tan(phi_h)
                    te = (1.0 - D) * th
                    dphidD = -th / (1.0 + te * te) if math.atan(te) > min(params[P_PHIRES], phi_h) else 0.0
                    dFdD = params[P_COH] * cphi + dFdphi * dphidD
                    Hd = -dFdD * trn / span
                    if nCn + H + Hd > 0.1 * nCn:
                        H += Hd
            dl = F / (nCn + H)
            ltr = lam * trn * dl
            g2 = 2.0 * G * dl
            ox, oy, oz = sx, sy, sz
            xx -= ltr + g2 * nxx
            yy -= ltr + g2 * nyy
            zz -= ltr + g2 * nzz
            xy -= g2 * nxy
            yz -= g2 * nyz
            zx -= g2 * nzx
            eps_p += SQ23 * ndev * dl
            epsv += trn * dl
            D = _damage(epsv, D, params)
            phi, c = strength(eps_p, D, params)
            sphi = math.sin(phi)
            cphi = math.cos(phi)
            it += 1
            i1, j2, j3, sx, sy, sz = invariants(xx, yy, zz, xy, yz, zx)
            # deviator reversed or collapsed: the trial lies in the apex region
            sdot = ox * sx + oy * sy + oz * sz + 2.0 * (xy * (xy + g2 * nxy) + yz * (yz + g2 * nyz)
                                                         + zx * (zx + g2 * nzx))
            if j2 <= j2tiny or sdot <= 0.0:
                apex = True
                break
            F, R, Kt, dKt, th, c3 = surface(i1, j2, j3, sphi, cphi, c, A, e)
            scale = c + abs(i1 / 3.0) * sphi + 1e-30
            if F <= RETURN_TOL * scale:
                converged = True
                break
        if apex:
            # return the trial stress to the apex σ = −P_apex 1; plastic strain = C⁻¹(σ* − σ_apex)
            xx, yy, zz, xy, yz, zx = txx, tyy, tzz, txy, tyz, tzx
            eps_p = hist[i, 0]
            epsv = hist[i, 1]
            D = hist[i, 2]
            # strength depends on the plastic strain of the apex return: fixed point on P_apex
            # (a contraction: |dP_apex/dD · dD/dP_apex| ~ c·cotφ/(K(α − DINT)) ≪ 1 for soils)
            i1t, j2t, _j3t, _a, _b, _c = invariants(txx, tyy, tzz, txy, tyz, tzx)
            p_apex = A - c * math.cos(phi) / math.sin(phi)
            converged = False
            for _k in range(60):
                eps_p = hist[i, 0] + SQ23 * math.sqrt(2.0 * j2t) / (2.0 * G)
                epsv = hist[i, 1] + (i1t + 3.0 * p_apex) / (3.0 * K)
                D = _damage(epsv, hist[i, 2], params)
                phi, c = strength(eps_p, D, params)
                p_new = A - c * math.cos(phi) / math.sin(phi)
                dp = abs(p_new - p_apex)
                p_apex = p_new
                if dp <= RETURN_TOL * (c + abs(p_apex) * math.sin(phi)):
                    converged = True
                    break
            epsv = hist[i, 1] + (i1t + 3.0 * p_apex) / (3.0 * K)
            D = _damage(epsv, hist[i, 2], params)
            phi, c = strength(eps_p, D, params)
            p_apex = A - c * math.cos(phi) / math.sin(phi)
            xx = yy = zz = -p_apex
            xy = yz = zx = 0.0
            F = 0.0 if converged else dp
            scale = 1.0 if converged else c + abs(p_apex) * math.sin(phi)
            it += 1
        if visc > 0.0:
            xx += (txx - xx) * visc
            yy += (tyy - yy) * visc
            zz += (tzz - zz) * visc
            xy += (txy - xy) * visc
            yz += (tyz - yz) * visc
            zx += (tzx - zx) * visc
            eps_p = hist[i, 0] + (eps_p - hist[i, 0]) * (1.0 - visc)
            epsv = hist[i, 1] + (epsv - hist[i, 1]) * (1.0 - visc)
            D = _damage(epsv, hist[i, 2], params)
        stress[i, 0] = xx
        stress[i, 1] = yy
        stress[i, 2] = zz
        stress[i, 3] = xy
        stress[i, 4] = yz
        stress[i, 5] = zx
        hist[i, 0] = eps_p
        hist[i, 1] = epsv
        hist[i, 2] = D
        diag[i, 0] = 1.0 if converged else 2.0
        diag[i, 1] = float(it)
        diag[i, 2] = F / scale


# ------------------------------------------------------------------------------------- card
_FIELDS = {
    "RO": (0.0, INF, False, False),
    "NPLOT": (0.0, INF, True, False),
    "SPGRAV": (0.0, INF, False, False),
    "RHOWAT": (0.0, INF, False, False),
    "VN": (0.0, INF, True, False),
    "GAMMAR": (0.0, INF, True, False),
    "INTRMX": (1.0, 1000.0, True, True),
    "K": (0.0, INF, False, False),
    "G": (0.0, INF, False, False),
    "PHIMAX": (0.0, 0.5 * math.pi, False, False),
    "AHYP": (0.0, INF, True, False),
    "COH": (0.0, INF, False, False),
    "ECCEN": (0.5, 1.0, False, True),
    "AN": (0.0, 1.0, True, True),
    "ET": (0.0, INF, True, False),
    "MCONT": (0.0, INF, True, False),
    "PWD1": (0.0, 0.0, True, True),
    "PWKSK": (0.0, 0.0, True, True),
    "PWD2": (0.0, 0.0, True, True),
    "PHIRES": (0.0, 0.5 * math.pi, True, False),
    "DINT": (0.0, INF, True, False),
    "VDFM": (0.0, INF, True, False),
    "DAMLEV": (0.0, 1.0, True, True),
    "EPSMAX": (0.0, INF, True, False),
    "LCHAR": (0.0, INF, False, False),
}
_DEFAULTS = {"RHOWAT": 1000.0, "VN": 0.0, "GAMMAR": 0.0, "INTRMX": 10.0, "AHYP": 0.0, "AN": 0.0, "ET": 0.0,
             "MCONT": 0.0, "PWD1": 0.0, "PWKSK": 0.0, "PWD2": 0.0, "PHIRES": 0.0, "DINT": 0.0, "VDFM": 0.0,
             "DAMLEV": 0.0, "EPSMAX": 0.0}


def validate(card: dict) -> dict:
    for k in ("PWD1", "PWKSK", "PWD2"):
        if k in card and float(card[k]) != 0.0:
            raise MaterialCardError(
                f"fhwa_soil.{k} = {float(card[k]):g}: the pore-water law is not implemented; "
                "allowed range [0, 0] (pore water off, as in the paper)")
    out = check_fields(card, "fhwa_soil", _FIELDS, ("RO", "SPGRAV", "K", "G", "PHIMAX", "COH", "ECCEN"), _DEFAULTS)
    if out["INTRMX"] != int(out["INTRMX"]):
        raise MaterialCardError(f"fhwa_soil.INTRMX = {out['INTRMX']:g} must be an integer in [1, 1000]")
    apex_a = out["COH"] / math.tan(out["PHIMAX"])
    if out["AHYP"] >= apex_a:
        raise MaterialCardError(
            f"fhwa_soil.AHYP = {out['AHYP']:g} is outside the allowed range [0, COH·cot(PHIMAX) = {apex_a:g})")
    if out["PHIRES"] > out["PHIMAX"]:
        raise MaterialCardError(
            f"fhwa_soil.PHIRES = {out['PHIRES']:g} is outside the allowed range [0, PHIMAX = {out['PHIMAX']:g}]")
    if 0.0 < out["AN"] < 1.0 and out["ET"] <= 0.0:
        raise MaterialCardError(f"fhwa_soil.ET = {out['ET']:g}: with 0 < AN < 1 friction hardening needs ET > 0")
    if out["DINT"] > 0.0:
        if out["VDFM"] <= 0.0:
            raise MaterialCardError(f"fhwa_soil.VDFM = {out['VDFM']:g}: damage (DINT > 0) needs VDFM > 0 (J/m²)")
        if "LCHAR" not in out:
            raise MaterialCardError("fhwa_soil.LCHAR is missing: damage (DINT > 0) needs the element/particle "
                                    "length LCHAR (m) of the placeholder damage law")
    return out


def air_void_strain(card: dict) -> float:
    """ε_air = 1 − ρ/(ρ_w(1 + w))·(w + 1/SPGRAV), w = MCONT (MATERIALS.md §1)."""
    c = validate(card)
    w = c["MCONT"]
    return 1.0 - c["RO"] / (c["RHOWAT"] * (1.0 + w)) * (w + 1.0 / c["SPGRAV"])


def pack(card: dict) -> np.ndarray:
    c = validate(card)
    p = np.zeros(N_PARAMS)
    p[P_RO] = c["RO"]
    p[P_K] = c["K"]
    p[P_G] = c["G"]
    p[P_PHIMAX] = c["PHIMAX"]
    p[P_AHYP] = c["AHYP"]
    p[P_COH] = c["COH"]
    p[P_E] = c["ECCEN"]
    hard = 0.0 < c["AN"] < 1.0
    p[P_PHI0] = c["AN"] * c["PHIMAX"] if hard else c["PHIMAX"]
    p[P_ET] = c["ET"]
    p[P_HARD] = 1.0 if hard else 0.0
    p[P_DINT] = c["DINT"]
    if c["DINT"] > 0.0:
        p[P_ALPHA] = c["DINT"] + 2.0 * c["VDFM"] / (c["COH"] * c["LCHAR"])
        p[P_DAMAGE] = 1.0
    p[P_PHIRES] = c["PHIRES"]
    p[P_INTRMX] = c["INTRMX"]
    p[P_ETA] = c["GAMMAR"]
    return p


FHWA_SOIL = register(
    MaterialModel(
        name="fhwa_soil",
        kernel=fhwa_kernel,
        history=("eps_p", "epsv_p", "damage"),
        validate=validate,
        pack=pack,
        density=lambda card: float(card["RO"]),
        bulk_modulus=lambda card: float(validate(card)["K"]),
        shear_modulus=lambda card: float(validate(card)["G"]),
        description="*MAT_147-like modified Mohr–Coulomb soil (hardening, damage, rate: placeholders)",
        extras={"return_tol": RETURN_TOL},
    )
)


@njit(cache=True)
def yield_gradient(sig, sphi, A, e):
    """∂F/∂σ at a Voigt stress ``sig`` as a (6,) array (tensor components; B1, tests), computed by
    the kernel's own path (:func:`surface` + :func:`gradient_inv`)."""
    i1, j2, j3, sx, sy, sz = invariants(sig[0], sig[1], sig[2], sig[3], sig[4], sig[5])
    scale = abs(i1) + math.sqrt(max(j2, 0.0)) + 1e-30
    _F, R, K, dK, th, c3 = surface(i1, j2, j3, sphi, math.sqrt(1.0 - sphi * sphi), 0.0, A, e)
    g = gradient_inv(sx, sy, sz, sig[3], sig[4], sig[5], j2, j3, th, c3, K, dK, R, sphi, A, e,
                     1e-24 * scale * scale)
    out = np.empty(6)
    for k in range(6):
        out[k] = g[k]
    return out
