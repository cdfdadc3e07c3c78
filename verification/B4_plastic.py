"""B4 — plastic_kinematic (*MAT_003-like) and isotropic_plastic (*MAT_012-like) in uniaxial stress.

References (VERIFICATION.md B4, MATERIALS.md §3–4): monotonic tension reaches SIGY at ε = SIGY/E,
then the slope E·E_p/(E + E_p) (E_p = E·ETAN/(E − ETAN) for *MAT_003, E_p = ETAN for *MAT_012, where
E = 9KG/(3K + G)). Cyclic loading ±: with BETA = 0 (kinematic) the reverse yield stress is
σ_max − 2·SIGY (Bauschinger shift), with BETA = 1 (isotropic) it is −σ_max. The reverse yield
stress is measured as the intersection of the elastic unloading line and the reverse plastic line
(two points each), and the whole cyclic curve is compared with an independent 1-D
mixed-hardening integration (exact for linear hardening): max |σ − σ_1D| ≤ 1e-9·SIGY.
Cards: the paper's stem (maize_stem, ETAN chosen 0.65 MPa) and root level 4; for the cycles a stem
card with ETAN = E/10 so that hardening is visible.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "J2 models: yield at SIGY/E, hardening slope, Bauschinger shift (BETA 0 vs 1)"
QUICK = True
SOURCE = "VERIFICATION.md B4; MATERIALS.md §3-4; primary paper Table 4"


def _oned(E, sigy, Ep, beta, eps):
    """1-D linear mixed hardening, exact radial return (independent reference)."""
    s = 0.0
    a = 0.0
    ep = 0.0
    out = [0.0]
    for k in range(1, eps.size):
        st = s + E * (eps[k] - eps[k - 1])
        xi = st - a
        f = abs(xi) - (sigy + beta * Ep * ep)
        if f > 0:
            dl = f / (E + Ep)
            sg = np.sign(xi)
            st -= E * dl * sg
            a += (1 - beta) * Ep * dl * sg
            ep += dl
        s = st
        out.append(s)
    return np.array(out)


def _intersect(e, s, i_el, i_pl):
    """Intersection of the line through points i_el (two elastic) and i_pl (two plastic)."""
    (e1, e2), (s1, s2) = e[i_el], s[i_el]
    m1 = (s2 - s1) / (e2 - e1)
    (e3, e4), (s3, s4) = e[i_pl], s[i_pl]
    m2 = (s4 - s3) / (e4 - e3)
    ex = (s3 - s1 + m1 * e1 - m2 * e3) / (m1 - m2)
    return s1 + m1 * (ex - e1)


def run(ctx):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from materials import library, point_driver as pd

    rows = []
    stem = library.load("maize_stem")
    root = library.load("maize_root_level_4")
    E_s = stem["E"]
    Ep_s = E_s * stem["ETAN"] / (E_s - stem["ETAN"])
    K_r, G_r = root["BULK"], root["G"]
    E_r = 9 * K_r * G_r / (3 * K_r + G_r)
    for name, card, E, Ep in (("stem (plastic_kinematic)", stem, E_s, Ep_s),
                              ("root level 4 (isotropic_plastic)", root, E_r, root["ETAN"])):
        ey = card["SIGY"] / E
        n_el = 20
        eps = np.concatenate([np.linspace(0, ey, n_el + 1)[1:], np.linspace(ey, 4 * ey, 31)[1:]])
        r = pd.uniaxial(card, eps)
        s = r.stress[:, 2]
        rows.append(compare("B4_plastic", f"{name}: stress at ε = SIGY/E", s[n_el], card["SIGY"], 1e-9, unit="Pa",
                            source=SOURCE, note=f"plastic flag at that step {r.diag[n_el, 0]:g}, next {r.diag[n_el + 1, 0]:g}"))
        slope = (s[-1] - s[n_el]) / (eps[-1] - ey)
        rows.append(compare("B4_plastic", f"{name}: hardening slope", slope, E * Ep / (E + Ep), 1e-6, unit="Pa",
                            source=SOURCE))
        rows.append(compare("B4_plastic", f"{name}: lateral stress (uniaxial control)",
                            float(np.max(np.abs(r.stress[:, :2]))) / card["SIGY"], 0.0, 1e-8, relative=False))
    # cycles
    fig, ax = plt.subplots(figsize=(6, 4.5))
    plot = ctx.plot_path("B4_bauschinger.png")
    E = E_s
    etan = E / 10.0
    Ep = E * etan / (E - etan)
    sigy = stem["SIGY"]
    ey = sigy / E
    n = 200 if ctx.quick else 800
    eps = np.concatenate([np.linspace(0, 3 * ey, n + 1), np.linspace(3 * ey, -3 * ey, 2 * n + 1)[1:]])
    for beta in (0.0, 1.0):
        card = dict(stem, ETAN=etan, BETA=beta)
        r = pd.uniaxial(card, eps[1:])
        s = r.stress[:, 2]
        ref = _oned(E, sigy, Ep, beta, eps)
        rows.append(compare("B4_plastic", f"cyclic curve vs 1-D exact, BETA={beta:g}: max |Δσ|/SIGY",
                            float(np.max(np.abs(s - ref))) / sigy, 0.0, 1e-9, relative=False, source=SOURCE))
        smax = s[n]
        flags = r.diag[:, 0]
        rev = np.flatnonzero(flags[n + 1:] > 0)[0] + n + 1  # first plastic step after reversal
        srev = _intersect(eps, s, np.array([rev - 2, rev - 1]), np.array([rev + 1, rev + 2]))
        ref_rev = smax - 2 * sigy if beta == 0.0 else -smax
        rows.append(compare("B4_plastic", f"reverse yield stress, BETA={beta:g}", srev, ref_rev, 1e-9, unit="Pa",
                            source=SOURCE, plots=[str(plot)],
                            note=("kinematic: σ_max − 2 SIGY" if beta == 0 else "isotropic: −σ_max")
                            + f" (σ_max = {smax / 1e6:.4f} MPa)"))
        ax.plot(eps * 100, s / 1e6, label=f"BETA = {beta:g}")
        ax.plot([eps[rev] * 100], [srev / 1e6], "o", mfc="none", color=ax.lines[-1].get_color())
    ax.set_xlabel("axial strain (%)")
    ax.set_ylabel("axial stress (MPa)")
    ax.set_title("plastic_kinematic uniaxial cycle (ETAN = E/10): Bauschinger shift")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(plot, dpi=110)
    plt.close(fig)
    return rows
