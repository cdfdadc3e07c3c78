"""C3 — slender root cantilever vs Euler–Bernoulli PL³/(3EI), with convergence (VERIFICATION.md C3).

Root of level 4 (d = 4 mm; card ``maize_root_level_4``: E = 9KG/(3K + G) = 582.0 MPa, ν = 0.30 from
G = 223.85 MPa, BULK = 485 MPa), L = 20 d = 80 mm, gmsh P1 tetrahedra of size h = d/n; base z = 0
clamped, tip load P = 1 mN (δ/L ≈ 1e-4: linear) spread equally over the tip-face nodes. Deflection:
mean x-displacement of the tip-face nodes. Reference: δ_EB = PL³/(3EI), I = πd⁴/64 (the exact
circle; the shear term PL/(κGA) adds 0.3 % at L/d = 20 and is not part of the reference).

The static state is the solution of the FEM part's own discrete equations: scikit-fem's stiffness
solve, with the EXPLICIT operator (:func:`spgfem.fem.static.linear_operator`, the part's time-loop
kernels) applied to it and compared with scikit-fem's K u (≤ 1e-12 relative to the round-off scale
‖|K||u|‖ of the sums; the direct solve's own residual is ~1e-8 ‖f‖ on this ill-conditioned beam) — so it is the state the explicit solver relaxes to
(tests/test_fem.py shows that relaxation on a block to ≤ 0.5 %).

Finding: linear tets lock in bending; the tip deflection converges from below at an observed order
≈ 1.5 (measured: −13.8 % at d/4, −7.8 % at d/6, −4.9 % at d/8, −2.4 % at d/12, 127 531 tets).
Full mode: the finest mesh h = d/12 must be within 3 % (spec). Quick mode (d/4, d/6, d/8, about
10 s): the Richardson extrapolation h → 0 of the three (order fitted from them) must be within 3 %;
the finest-mesh error is in the note. The paper's 1 mm elements on a 4 mm root are h = d/4.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "FEM slender root cantilever (P1 tets) vs Euler–Bernoulli, convergence in h"
QUICK = False  # the direct 3 % criterion needs h = d/12 (127 531 tets, about a minute)
SOURCE = "Euler–Bernoulli cantilever δ = PL³/(3EI); card: primary paper Table 4, root level 4"


def deflection(n: int, d: float = 4e-3, L_over_d: float = 20.0, P: float = 1e-3):
    import materials.library as lib
    from spgfem.fem import FEMPart
    from spgfem.fem.meshes import cylinder_tets
    from spgfem.fem.static import linear_operator, solve_static

    card = lib.load("maize_root_level_4")
    K, G = card["BULK"], card["G"]
    E = 9 * K * G / (3 * K + G)
    nu = (3 * K - 2 * G) / (2 * (3 * K + G))
    L = L_over_d * d
    X, T = cylinder_tets(d / 2, L, d / n)
    base = np.flatnonzero(X[:, 2] < 1e-9 * L)
    tip = np.flatnonzero(X[:, 2] > L * (1 - 1e-9))
    F = np.zeros_like(X)
    F[tip, 0] = P / tip.size
    u = solve_static(X, T, "tetra", E, nu, F, {0: base, 1: base, 2: base})
    part = FEMPart(X, T, "tetra", card, name="root")
    from spgfem.fem.static import stiffness

    Ks, nd = stiffness(X, T, "tetra", E, nu)
    x = np.zeros(Ks.shape[0])
    for c in range(3):
        x[nd[c]] = u[:, c]
    y = Ks @ x
    Ku_sk = np.stack([y[nd[c]] for c in range(3)], axis=1)
    Ku = linear_operator(part, u)          # K u from the explicit time-loop kernels
    free = np.setdiff1d(np.arange(X.shape[0]), base)
    ya = abs(Ks) @ np.abs(x)                # round-off scale of the sums Σ_j K_ij u_j
    scale = np.stack([ya[nd[c]] for c in range(3)], axis=1)
    res = float(np.linalg.norm((Ku - Ku_sk)[free]) / np.linalg.norm(scale[free]))
    I = np.pi * d ** 4 / 64
    ref = P * L ** 3 / (3 * E * I)
    return float(u[tip, 0].mean()), ref, res, part.n_el


def richardson(hs, ws):
    """(w_∞, order p) from three resolutions h1 > h2 > h3: w_h = w_∞ + C h^p (solved for p by bisection)."""
    h1, h2, h3 = hs
    w1, w2, w3 = ws

    def g(p):
        return (w1 - w2) / (h1 ** p - h2 ** p) - (w2 - w3) / (h2 ** p - h3 ** p)

    lo, hi = 0.2, 4.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.sign(g(mid)) == np.sign(g(lo)):
            lo = mid
        else:
            hi = mid
    p = 0.5 * (lo + hi)
    C = (w2 - w3) / (h2 ** p - h3 ** p)
    return w3 - C * h3 ** p, p


def run(ctx):
    ns = (4, 6, 8) if ctx.quick else (4, 6, 8, 12)
    data = [deflection(n) for n in ns]
    ws = np.array([d[0] for d in data])
    ref = data[0][1]
    res = max(d[2] for d in data)
    errs = ws / ref - 1
    hs = 1.0 / np.array(ns, dtype=float)
    w_inf, p = richardson(hs[-3:], ws[-3:])
    conv = ", ".join(f"d/{n}: {100 * e:+.2f} % ({d[3]} tets)" for n, e, d in zip(ns, errs, data))
    plots = []
    try:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.loglog(hs * 4.0, np.abs(errs) * 100, "o-", label="|δ/δ_EB − 1| (P1 tets)")
        ax.set_xlabel("h (mm)")
        ax.set_ylabel("error (%)")
        ax.axhline(3.0, color="k", ls="--", lw=0.8, label="3 %")
        ax.legend()
        fig.tight_layout()
        path = ctx.plot_path("C3_root_cantilever.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        plots = [str(path)]
    except Exception:
        pass
    rows = [compare("C3_root_cantilever", "explicit operator vs scikit-fem stiffness at the static state "
                    "‖K_explicit u − K_skfem u‖ / ‖|K||u|‖ (all resolutions)", res, 1e-12, 0.0, relative=False, mode="le",
                    source="ours: the explicit kernels are the static operator")]
    if ctx.quick:
        rows.append(compare("C3_root_cantilever", "tip deflection, Richardson h → 0 from d/4, d/6, d/8, vs PL³/(3EI)",
                            w_inf, ref, 0.03, unit="m", source=SOURCE, plots=plots,
                            note=f"observed order {p:.2f}; {conv}"))
    else:
        rows.append(compare("C3_root_cantilever", f"tip deflection at h = d/{ns[-1]} vs PL³/(3EI)", ws[-1], ref, 0.03,
                            unit="m", source=SOURCE, plots=plots,
                            note=f"observed order {p:.2f} (last three); Richardson h → 0: {100 * (w_inf / ref - 1):+.2f} %; "
                                 f"{conv}"))
    rows.append(compare("C3_root_cantilever", "observed convergence order of the tip deflection", p, 1.0, 0.0,
                        relative=False, mode="ge", source="ours: P1 tets converge at ≥ first order in h",
                        note=conv))
    return rows
