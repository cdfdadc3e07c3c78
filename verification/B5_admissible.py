"""B5 — returned stresses never lie outside the yield surface beyond the documented tolerance;
objectivity of the update.

For every plastic model, N points start from zero stress and take 6 random strain increments each
(normal components of a few yield strains, shear included, hardening/damage/dilatancy/cut-off
switched on where the model has them). After every step the yield function is evaluated
independently of the kernel's own residual with the point's current strength:

* fhwa_soil: F(σ; φ(ε̄p, D), c(D)) / (c + |P| sinφ) ≤ RETURN_TOL (1e-8) — points the kernel flagged
  as unconverged (diag 2) are counted and reported separately and must be 0 here. The paper's card
  uses INTRMX = 10; the hardening + damage + AHYP + e = 0.55 card uses INTRMX = 20: with 10, 2 of
  its 24 000 updates (increments of ~1.5 yield strains) stop at F/scale ≈ 1–2e-8 and are flagged —
  correctly reported, see tests/test_materials_models.py::test_intrmx_one_is_reported;
* mohr_coulomb: max of the six planes and the cut-off, / (c + |σ|) ≤ 1e-10 (exact return);
* J2 models: (σ̄_rel − σ_y)/σ_y ≤ 1e-12.

Objectivity: for random rotations Q, updating (QσQᵀ, QΔεQᵀ, rotated back stress) gives Qσ_new Qᵀ
within 1e-9 relative (the models are isotropic). The hypothesis property tests in
tests/test_materials_properties.py repeat both checks on drawn increments.
"""
from __future__ import annotations

import math

import numpy as np

from verification.harness import compare

TITLE = "Property checks: returned stresses admissible (all plastic models), objectivity"
QUICK = True
SOURCE = "VERIFICATION.md B5; tolerances documented in each model module"


def _cards():
    from materials import library

    soil = library.load("maize_inner_soil")
    c, phi = soil["COH"], soil["PHIMAX"]
    return {
        "fhwa_soil (inner soil)": soil,
        "fhwa_soil (AHYP, e=0.55, hardening, damage)": dict(soil, AHYP=0.1 * c / math.tan(phi), ECCEN=0.55, AN=0.6,
                                                            ET=2.0, DINT=0.002, VDFM=50.0, LCHAR=0.005,
                                                            PHIRES=0.2, INTRMX=20),
        "mohr_coulomb (ψ < φ, TCUT)": dict(model="mohr_coulomb", RO=2000.0, GMOD=1.34e6, RNU=0.42, PHI=phi,
                                           CVAL=c, PSI=0.1, TCUT=0.3 * c / math.tan(phi)),
        "plastic_kinematic (BETA 0.5)": dict(library.load("maize_stem"), ETAN=28e6, BETA=0.5),
        "isotropic_plastic (root 1)": library.load("maize_root_level_1"),
    }


def _rand_sym(rng, n, scale):
    d = rng.normal(0.0, scale, (n, 6))
    d[:, 3:] *= 0.5
    return d


def yield_excess(model_name, card, params, stress, hist):
    """Independent yield-function value per point, normalised (≤ 0 inside)."""
    from materials.fhwa import strength, yield_function

    n = stress.shape[0]
    out = np.empty(n)
    if model_name == "fhwa_soil":
        for i in range(n):
            phi, c = strength(hist[i, 0], hist[i, 2], params)
            sig = stress[i]
            F = yield_function(sig, math.sin(phi), math.cos(phi), c, params[4], params[6])
            P = -(sig[0] + sig[1] + sig[2]) / 3.0
            out[i] = F / (c + abs(P) * math.sin(phi))
        return out
    if model_name == "mohr_coulomb":
        sp, cp, c, tcut, on = params[3], params[4], params[5], params[7], params[8] > 0.5
        for i in range(n):
            s = stress[i]
            m = np.array([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]])
            l1, l2, l3 = np.sort(np.linalg.eigvalsh(m))[::-1]
            f = (l1 - l3) + (l1 + l3) * sp - 2 * c * cp
            if on:
                f = max(f, l1 - tcut)
            out[i] = f / (c + np.max(np.abs(s)))
        return out
    # J2 models: relative stress against the current yield stress
    if model_name == "plastic_kinematic":
        sigy, Ep, beta = params[3], params[4], params[5]
        alpha = hist[:, 1:7]
        syld = sigy + beta * Ep * hist[:, 0]
    else:
        sigy, Ep = params[3], params[4]
        alpha = np.zeros((n, 6))
        syld = sigy + Ep * hist[:, 0]
    m = stress[:, :3].mean(axis=1)
    x = stress - alpha
    x[:, :3] -= m[:, None]
    seq = np.sqrt(1.5 * (np.sum(x[:, :3] ** 2, axis=1) + 2 * np.sum(x[:, 3:] ** 2, axis=1)))
    return (seq - syld) / syld


def _rot(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def _to_m(v):
    return np.array([[v[0], v[3], v[5]], [v[3], v[1], v[4]], [v[5], v[4], v[2]]])


def _to_v(m):
    return np.array([m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[1, 2], m[2, 0]])


def run(ctx):
    import materials
    from materials.fhwa import RETURN_TOL

    rows = []
    rng = np.random.default_rng(2024)
    n = 4000 if ctx.quick else 100000
    tol = {"fhwa_soil": RETURN_TOL * (1 + 1e-6), "mohr_coulomb": 1e-10, "plastic_kinematic": 1e-12,
           "isotropic_plastic": 1e-12}
    for label, card in _cards().items():
        model, valid, params = materials.load_card(card)
        G = model.shear_modulus(valid)
        ystrain = (valid.get("COH", valid.get("CVAL", valid.get("SIGY", 1.0)))) / (2 * G)
        stress = np.zeros((n, 6))
        hist = np.zeros((n, model.n_hist))
        diag = np.zeros((n, 3))
        spin = np.zeros((n, 3))
        worst = -np.inf
        unconv = 0
        plastic = 0
        for _step in range(6):
            deps = _rand_sym(rng, n, 1.5 * ystrain)
            deps[:, :3] -= 0.5 * ystrain  # bias toward compression (soils)
            model.kernel(stress, hist, deps, spin, 1e-3, params, diag)
            unconv += materials.count_unconverged(diag)
            plastic += int(np.count_nonzero(diag[:, 0] > 0))
            ok = diag[:, 0] < 1.5
            ex = yield_excess(model.name, valid, params, stress, hist)
            worst = max(worst, float(np.max(ex[ok])))
        rows.append(compare("B5_admissible", f"{label}: max normalised F after return ({6 * n} updates)",
                            worst, tol[model.name], 0.0, mode="le", relative=False, source=SOURCE,
                            note=f"plastic updates {plastic}, unconverged {unconv}"))
        rows.append(compare("B5_admissible", f"{label}: unconverged returns", float(unconv), 0.0, 0.0,
                            relative=False, source=SOURCE))
        # objectivity
        m = 200
        s0 = stress[:m].copy()
        h0 = hist[:m].copy()
        de = _rand_sym(rng, m, 1.5 * ystrain)
        s_a, h_a = s0.copy(), h0.copy()
        model.kernel(s_a, h_a, de, np.zeros((m, 3)), 1e-3, params, np.zeros((m, 3)))
        s_b = np.empty_like(s0)
        h_b = h0.copy()
        de_b = np.empty_like(de)
        Qs = [_rot(rng) for _ in range(m)]
        for i, Q in enumerate(Qs):
            s_b[i] = _to_v(Q @ _to_m(s0[i]) @ Q.T)
            de_b[i] = _to_v(Q @ _to_m(de[i]) @ Q.T)
            if model.name == "plastic_kinematic":
                h_b[i, 1:7] = _to_v(Q @ _to_m(h0[i, 1:7]) @ Q.T)
        model.kernel(s_b, h_b, de_b, np.zeros((m, 3)), 1e-3, params, np.zeros((m, 3)))
        err = 0.0
        for i, Q in enumerate(Qs):
            expect = _to_v(Q @ _to_m(s_a[i]) @ Q.T)
            err = max(err, float(np.max(np.abs(s_b[i] - expect)) / (np.max(np.abs(s_a[i])) + 1e-30)))
        rows.append(compare("B5_admissible", f"{label}: objectivity max rel. error ({m} rotations)", err, 0.0, 1e-9,
                            relative=False, source=SOURCE))
    return rows
