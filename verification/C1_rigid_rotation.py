"""C1 — rigid rotation of a tet block by 90° in 100 steps leaves it stress-free (VERIFICATION.md C1).

A block of P1 tetrahedra (1 × 0.5 × 0.25 m, Kuhn split of a 6 × 4 × 2 grid, 288 tets) made of the
maize root level-1 card (isotropic_plastic, primary paper Table 4) and of an elastic card is given
the prescribed motion x(t_n) = R(θ_n)(X − X_c) + X_c, θ_n = n·(π/2)/100, about the axis (1, 1, 1)/√3,
and the FEM part's force is evaluated every step (its material state advances with the motion).

Reference: 0 — a rigid motion produces no strain. The midpoint kinematics of
:mod:`spgfem.fem.kernels` give ΔL = 2(R − I)(R + I)⁻¹ for a rotation increment R, which is exactly
skew (the Cayley transform), so Δε = 0 to round-off. Pass: max |σ| < 1e-6 E over all steps and
points (spec), and max nodal |f| < 1e-6 E h² (h the edge length).

Second check (ours): a block pre-stretched to σ_xx = σ₀ (uniaxial strain 1e-4, elastic card), then
rotated by 90° about z in 100 steps. (a) The stress equals, to round-off (≤ 1e-10 |σ₀|), the
independent numpy replay of the discrete update σ ← σ + Ωσ − σΩ with Ω = skew[2(R_i − I)(R_i + I)⁻¹]
(R_i the rotation increment) — this pins the spin the part hands to the material kernel (sign,
factor, axis). (b) The first-order Jaumann update drifts from the exact R σ₀ Rᵀ by O(θ²/N)
(measured 1.44 % of |σ₀| at N = 100 for this state, the closed form |s|((1 + 4 tan²(Δθ/2))^{N/2} − 1)
of the in-plane deviator); the row checks the observed order in 1/N ≥ 0.9 (100 vs 200 steps).
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "FEM rigid rotation 90° in 100 steps: stress-free; prestress rotates with the body"
QUICK = True
SOURCE = "VERIFICATION.md C1 (analytic: a rigid motion carries no strain)"


def _rotation(axis, theta):
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def rotate_block(card, axis=(1.0, 1.0, 1.0), n_steps=100, angle=np.pi / 2, prestrain=0.0):
    from spgfem.fem import FEMPart
    from spgfem.integrator import new_state
    from spgfem.model import box_mesh

    X, cells, _ = box_mesh((1.0, 0.5, 0.25), (6, 4, 2), cell_type="tetra")
    part = FEMPart(X, cells, "tetra", card, name="block")
    st = new_state(X)
    part.initialize(st)
    f = np.zeros_like(X)
    Xc = X.mean(axis=0)
    smax = 0.0
    fmax = 0.0
    if prestrain:
        for k in range(1, 11):  # uniaxial strain along x in 10 steps
            st.u[:, 0] = prestrain * k / 10.0 * (X[:, 0] - Xc[0])
            f.fill(0.0)
            part.add_forces(st, f)
    s0 = part.element_stress()[0].copy()
    Y0 = X + st.u
    for n in range(1, n_steps + 1):
        R = _rotation(axis, angle * n / n_steps)
        st.u[:] = (Y0 - Xc) @ R.T + Xc - X
        f.fill(0.0)
        part.add_forces(st, f)
        smax = max(smax, float(np.abs(part.stress).max()))
        fmax = max(fmax, float(np.abs(f).max()))
    return part, smax, fmax, s0, _rotation(axis, angle)


def _voigt_to_mat(s):
    return np.array([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]])


def _mat_to_voigt(S):
    return np.array([S[0, 0], S[1, 1], S[2, 2], S[0, 1], S[1, 2], S[2, 0]])


def run(ctx):
    from spgfem.fem.threads import limited_threads

    with limited_threads(1):  # small models: one thread (see spgfem.fem.threads)
        return _run(ctx)


def _run(ctx):
    import materials.library as lib

    rows = []
    root = lib.load("maize_root_level_1")
    E_root = 9.0 * root["BULK"] * root["G"] / (3.0 * root["BULK"] + root["G"])
    h = 0.125
    for label, card, E in (("root level 1 (isotropic_plastic)", root, E_root),
                           ("elastic E = 1 MPa", {"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3}, 1e6)):
        _, smax, fmax, _, _ = rotate_block(card)
        rows.append(compare("C1_rigid_rotation", f"max |σ| / E after 90° about (1,1,1), {label}", smax / E,
                            1e-6, 0.0, relative=False, mode="le", source=SOURCE))
        rows.append(compare("C1_rigid_rotation", f"max nodal |f| / (E h²), {label}", fmax / (E * h * h),
                            1e-6, 0.0, relative=False, mode="le", source=SOURCE))
    # prestressed block rotated about z: σ follows the discrete Jaumann–midpoint prediction, and
    # converges to R σ0 Rᵀ at first order in the step angle
    card = {"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3}
    errs = {}
    for n_steps in (100, 200):
        part, _, _, s0, R = rotate_block(card, axis=(0.0, 0.0, 1.0), prestrain=1e-4, n_steps=n_steps)
        S = _voigt_to_mat(s0)
        Ri = _rotation((0.0, 0.0, 1.0), np.pi / 2 / n_steps)
        Lm = 2.0 * (Ri - np.eye(3)) @ np.linalg.inv(Ri + np.eye(3))
        Om = 0.5 * (Lm - Lm.T)
        for _ in range(n_steps):
            S = S + Om @ S - S @ Om
        pred = _mat_to_voigt(S)
        exact = _mat_to_voigt(R @ _voigt_to_mat(s0) @ R.T)
        scale = np.abs(s0).max()
        if n_steps == 100:
            e_pred = float(np.abs(part.stress - pred[None, :]).max() / scale)
            rows.append(compare("C1_rigid_rotation", "prestressed block, 90° about z in 100 steps: "
                                "max |σ − σ_pred| / |σ₀| (σ_pred: the discrete Jaumann update with "
                                "Ω = skew 2(R−I)(R+I)⁻¹, numpy)", e_pred, 1e-10, 0.0, relative=False,
                                mode="le", source="ours: discrete objectivity of midpoint kinematics + Jaumann"))
        errs[n_steps] = float(np.abs(part.stress - exact[None, :]).max() / scale)
    order = float(np.log2(errs[100] / errs[200]))
    rows.append(compare("C1_rigid_rotation", "prestressed block: observed order of |σ − Rσ₀Rᵀ| in the step "
                        "angle (100 vs 200 steps)", order, 0.9, 0.0, relative=False, mode="ge",
                        source="ours: the kernels' Jaumann update σ + Ωσ − σΩ is first order",
                        note=f"|σ − Rσ₀Rᵀ|/|σ₀| = {errs[100]:.3e} (100 steps), {errs[200]:.3e} (200 steps)"))
    return rows
