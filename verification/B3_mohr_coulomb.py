"""B3 — Mohr–Coulomb: closed-form strengths, edge and apex returns, tension cut-off, and the return
against an independent closest-point projection.

References (MATERIALS.md §2, VERIFICATION.md B3), c = 10 kPa, φ = 30°:
UCS = 2c cosφ/(1 − sinφ) = 34.6410 kPa; triaxial σ₁f = σ₃N_φ + 2c√N_φ = 184.641, 334.641,
634.641 kPa at σ₃ = 50, 100, 200 kPa (≤ 0.1 %). Dedicated paths: triaxial extension (σ₁ = σ₂, the
right edge), strain-driven triaxial compression (σ₂ = σ₃, left edge), isotropic extension (apex at
mean stress c·cotφ), uniaxial tension with TCUT (axial stress → TCUT), ψ = 0 (no plastic volume
change). Independent check: for associated flow (ψ = φ) the return is the closest point of the
elastic domain in the energy norm (σ − σ*):C⁻¹:(σ − σ*); scipy SLSQP over the three principal
stresses with the six unordered Mohr–Coulomb planes and three cut-off planes gives it for random
trial states (tolerance 1e-6 relative to c + |σ*|).
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from verification.harness import compare

TITLE = "Mohr-Coulomb: UCS, triaxial strengths, edge/apex/cut-off returns, closest-point check"
QUICK = True
SOURCE = "MATERIALS.md §2; VERIFICATION.md B3 (closed forms)"
PHI = math.radians(30.0)
C = 10e3
CARD = dict(model="mohr_coulomb", RO=2000.0, GMOD=5e6, RNU=0.3, PHI=PHI, CVAL=C, PSI=PHI)


def _cpp(trial, K, G, phi, c, tcut):
    """Closest point (energy norm) of principal trial stresses, scipy SLSQP (associated flow)."""
    from scipy.optimize import minimize

    lam = K - 2 * G / 3
    D = lam * np.ones((3, 3)) + 2 * G * np.eye(3)
    Dinv = np.linalg.inv(D)
    sp, cp = math.sin(phi), math.cos(phi)
    cons = []
    for i, j in itertools.permutations(range(3), 2):
        cons.append({"type": "ineq", "fun": (lambda s, i=i, j=j: -((s[i] - s[j]) + (s[i] + s[j]) * sp - 2 * c * cp) / c)})
    if tcut is not None:
        for i in range(3):
            cons.append({"type": "ineq", "fun": (lambda s, i=i: -(s[i] - tcut) / c)})
    sc = c

    def obj(x):
        d = x * sc - trial
        return 0.5 * d @ Dinv @ d * G / sc ** 2

    def jac(x):
        d = x * sc - trial
        return (Dinv @ d) * G / sc

    cons_x = [{"type": "ineq", "fun": (lambda x, f=cc["fun"]: f(x * sc))} for cc in cons]
    apex = c / math.tan(phi)
    x0 = np.full(3, min(apex, tcut if tcut is not None else apex) - c) / sc
    best = None
    for start in (x0, np.clip(trial, None, apex) / sc):
        r = minimize(obj, start, jac=jac, constraints=cons_x, method="SLSQP",
                     options={"ftol": 1e-15, "maxiter": 500})
        if best is None or r.fun < best.fun:
            best = r
    return np.sort(best.x * sc)[::-1]


def run(ctx):
    from materials import point_driver as pd
    from materials.mohr_coulomb import pack

    rows = []
    n = 100 if ctx.quick else 400
    Nphi = (1 + math.sin(PHI)) / (1 - math.sin(PHI))
    res = pd.unconfined(CARD, 0.02, n)
    rows.append(compare("B3_mohr_coulomb", "UCS", res.peak_q, 34641.0, 1e-3, unit="Pa", source=SOURCE))
    rows.append(compare("B3_mohr_coulomb", "UCS vs 2c cosφ/(1−sinφ) (exact)", res.peak_q,
                        2 * C * math.cos(PHI) / (1 - math.sin(PHI)), 1e-9, unit="Pa", source=SOURCE))
    for s3, ref in ((50e3, 184.641e3), (100e3, 334.641e3), (200e3, 634.641e3)):
        r = pd.triaxial(CARD, s3, 0.05, n)
        s1 = r.peak_q + s3
        rows.append(compare("B3_mohr_coulomb", f"triaxial σ1f at σ3 = {s3 / 1e3:g} kPa", s1, ref, 1e-3, unit="Pa",
                            source=SOURCE, note=f"exact σ3Nφ+2c√Nφ = {(s3 * Nphi + 2 * C * math.sqrt(Nphi)) / 1e3:.6f} kPa; "
                                                f"return candidates used {sorted(int(x) for x in set(r.diag[1:, 1]))}"))
    # compression edge (σ1 = σ2 lateral > σ3 axial): strain-driven axial compression, lateral expansion
    p = pack(CARD)
    K, G = p[1], p[2]
    sp, r_mc = math.sin(PHI), 2 * C * math.cos(PHI)
    for label, ez, ex, pair, cand in (("compression edge (σ1 = σ2)", -0.02, 0.004, (0, 1), 3),
                                      ("extension edge (σ2 = σ3)", 0.02, -0.01, (0, 2), 4)):
        deps = np.zeros((n, 6))
        deps[:, 2] = ez / n
        deps[:, 0] = deps[:, 1] = ex / n
        r = pd.strain_path(CARD, deps)
        s = np.sort(np.linalg.eigvalsh(_voigt_to_mat(r.stress[-1])))[::-1]
        planes = {0: (s[0] - s[2]) + (s[0] + s[2]) * sp - r_mc,     # F1
                  1: (s[1] - s[2]) + (s[1] + s[2]) * sp - r_mc,     # F2
                  2: (s[0] - s[1]) + (s[0] + s[1]) * sp - r_mc}     # F3
        used = sorted(int(x) for x in set(r.diag[1:, 1]))
        rows.append(compare("B3_mohr_coulomb", f"{label} return: max |F| on its two planes / c",
                            max(abs(planes[pair[0]]), abs(planes[pair[1]])) / C, 0.0, 1e-9, relative=False,
                            source=SOURCE, note=f"candidates used {used}"))
        rows.append(compare("B3_mohr_coulomb", f"{label}: edge candidate {cand} used", float(cand in used), 1.0, 0.0,
                            relative=False))
    # apex: isotropic extension
    deps = np.zeros((n, 6))
    deps[:, :3] = 0.01 / n
    r = pd.strain_path(CARD, deps)
    rows.append(compare("B3_mohr_coulomb", "apex: mean stress after isotropic extension", -r.p[-1],
                        C / math.tan(PHI), 1e-9, unit="Pa", source="apex at mean stress c·cotφ",
                        note=f"deviator at end {np.ptp(r.stress[-1, :3]):.2e} Pa"))
    # apex, non-associated (ψ = 10°)
    cna = dict(CARD, PSI=math.radians(10.0))
    r = pd.strain_path(cna, deps)
    rows.append(compare("B3_mohr_coulomb", "apex (ψ = 10°): mean stress", -r.p[-1], C / math.tan(PHI), 1e-9,
                        unit="Pa", source="apex at mean stress c·cotφ"))
    # tension cut-off
    ct = dict(CARD, TCUT=5e3)
    r = pd.uniaxial(ct, np.linspace(0, 0.01, n + 1)[1:])
    rows.append(compare("B3_mohr_coulomb", "uniaxial tension with TCUT = 5 kPa: axial stress", float(r.stress[-1, 2]),
                        5e3, 1e-9, unit="Pa", source="Rankine cut-off σ1 ≤ TCUT"))
    # ψ = 0: no plastic volume change on the main plane
    c0 = dict(CARD, PSI=0.0)
    r = pd.triaxial(c0, 50e3, 0.05, n)
    rows.append(compare("B3_mohr_coulomb", "ψ = 0: plastic volumetric strain", float(r.hist_column("epsv_p")[-1]), 0.0,
                        1e-12, relative=False, source="non-associated flow, g with sinψ = 0 is isochoric"))
    # closest-point projection vs SLSQP
    rng = np.random.default_rng(7)
    m = 40 if ctx.quick else 200
    worst = 0.0
    for tc in (None, 3e3):
        card = dict(CARD) if tc is None else dict(CARD, TCUT=tc)
        pk = pack(card)
        for _ in range(m):
            trial = rng.normal(0, 40e3, 3) - rng.uniform(0, 40e3)
            st = np.zeros((1, 6))
            de = np.zeros((1, 6))
            lam = K - 2 * G / 3
            # strain increment producing this trial from zero stress
            de[0, :3] = trial / (2 * G) - lam * trial.sum() / (2 * G * 3 * K)
            from materials.mohr_coulomb import mohr_coulomb_kernel

            mohr_coulomb_kernel(st, np.zeros((1, 2)), de, np.zeros((1, 3)), 1.0, pk, np.zeros((1, 3)))
            got = np.sort(st[0, :3])[::-1]
            ref = _cpp(trial, K, G, PHI, C, tc)
            worst = max(worst, float(np.max(np.abs(got - ref)) / (C + np.max(np.abs(trial)))))
    rows.append(compare("B3_mohr_coulomb", f"return vs SLSQP closest point ({2 * m} random trials, with/without TCUT)",
                        worst, 0.0, 1e-6, relative=False, source="associated flow: return = energy-norm projection"))
    return rows


def _voigt_to_mat(s):
    return np.array([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]])
