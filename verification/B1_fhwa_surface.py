"""B1 — FHWA surface identities: K(π/3) = 1, K(0) = 1/e, analytic gradient vs finite differences.

Reference: MATERIALS.md §1 / primary paper eq. (5); the identities follow from eq. (5) by
substitution (θ = π/3: numerator and denominator both equal 3e² − 4e + 2, so K = 1; θ = 0:
√(4 − 4e + e²) = 2 − e gives K = (5 − 4e)/(e(5 − 4e)) = 1/e). Gradient: central differences of F
over the six stress components (tensor shear: a shear component enters s:s twice, so the
derivative of F with respect to the stored σ_xy is 2 ∂F/∂σ_xy), step 1e-6·|σ|; the largest error
relative to |∂F/∂σ| must be ≤ 1e-6 over random stress states covering θ near 0, π/6 and π/3,
ECCEN 0.55, 0.7, 1.0 and AHYP 0 and 0.1·c·cotφ.
"""
from __future__ import annotations

import math

import numpy as np

from verification.harness import compare

TITLE = "FHWA soil surface: K(θ) identities and analytic gradient vs finite differences"
QUICK = True
SOURCE = "MATERIALS.md §1 (eq. (5) of the primary paper); VERIFICATION.md B1"


def run(ctx):
    from materials.fhwa import k_theta, yield_function, yield_gradient

    rows = []
    for e in (0.55, 0.7, 1.0):
        K3, _ = k_theta(math.pi / 3.0, e)
        K0, _ = k_theta(0.0, e)
        rows.append(compare("B1_fhwa_surface", f"K(pi/3), e={e}", K3, 1.0, 1e-12, source=SOURCE))
        rows.append(compare("B1_fhwa_surface", f"K(0), e={e}", K0, 1.0 / e, 1e-12, source=SOURCE))
    rng = np.random.default_rng(1)
    c = 68500.0
    phi = 0.435
    n = 200 if ctx.quick else 2000
    for e in (0.55, 0.7, 1.0):
        for A in (0.0, 0.1 * c / math.tan(phi)):
            worst = 0.0
            for k in range(n):
                sig = rng.normal(0.0, 1e5, 6)
                if k % 4 == 1:  # near compression meridian (θ ≈ π/3)
                    sig[:] = -5e4
                    sig[2] -= 1e5
                    sig[3:] = 0
                    sig += rng.normal(0, 1e2, 6)
                elif k % 4 == 2:  # near extension meridian (θ ≈ 0)
                    sig[:] = -5e4
                    sig[2] += 1e5
                    sig[3:] = 0
                    sig += rng.normal(0, 1e2, 6)
                g = yield_gradient(sig, math.sin(phi), A, e)
                h = 1e-6 * np.max(np.abs(sig))
                fd = np.empty(6)
                for j in range(6):
                    sp = sig.copy()
                    sm = sig.copy()
                    sp[j] += h
                    sm[j] -= h
                    fd[j] = (yield_function(sp, math.sin(phi), math.cos(phi), c, A, e)
                             - yield_function(sm, math.sin(phi), math.cos(phi), c, A, e)) / (2 * h)
                ga = g.copy()
                ga[3:] *= 2.0  # d/dσ_xy of the stored component
                worst = max(worst, float(np.max(np.abs(ga - fd)) / np.max(np.abs(ga))))
            rows.append(compare("B1_fhwa_surface", f"gradient vs FD, e={e}, AHYP={A:.4g} Pa ({n} states)",
                                worst, 0.0, 1e-6, relative=False, source=SOURCE,
                                note="max relative error over the states"))
    return rows
