"""B2 — triaxial compression of the inner-soil card (fhwa_soil) at 0, 25, 50, 100 kPa confinement.

Reference: the peak deviator solved from F = 0 on the compression meridian (VERIFICATION.md B2):
σ = diag(−σ₃, −σ₃, −σ₃ − q), P = σ₃ + q/3, J₂ = q²/3, θ = π/3 (K = 1). The reference is computed
here independently of the kernel (numpy invariants of the principal stress state, eq. (4)–(5)
re-implemented, scipy ``brentq`` on F(q) = 0) and compared with the numbers the spec author solved:
AHYP = 0 → 142.19, 166.31, 190.42, 238.65 kPa; AHYP = 0.1·c·cotφ → 141.65, 165.85, 190.02,
238.33 kPa. Tolerance 0.5 % (VERIFICATION.md). The end of every path must lie on F = 0
(|F|/(c + P sinφ) ≤ 1e-6). Card: maize_inner_soil (c = 68.5 kPa, φ = 0.435 rad, e = 0.7), AN = 0,
no damage.

The surface as written (K = 1 on the compression meridian) is weaker than classic Mohr–Coulomb
with the same c and φ: the report shows both UCS values (mohr_coulomb model, 2c cosφ/(1 − sinφ)).
"""
from __future__ import annotations

import math

import numpy as np

from verification.harness import compare

TITLE = "fhwa_soil triaxial peaks (inner soil, 0-100 kPa) vs F = 0 root-find, and MC comparison"
QUICK = True
SOURCE = "VERIFICATION.md B2 (spec author's numbers), primary paper eq. (4)-(5), Table 3"
SPEC = {0.0: (142.19e3, 166.31e3, 190.42e3, 238.65e3), 0.1: (141.65e3, 165.85e3, 190.02e3, 238.33e3)}
CONF = (0.0, 25e3, 50e3, 100e3)


def _K(theta, e):
    u = np.cos(theta)
    q1 = 1.0 - e * e
    return (4 * q1 * u * u + (2 * e - 1) ** 2) / (2 * q1 * u + (2 * e - 1) * np.sqrt(4 * q1 * u * u + 5 * e * e - 4 * e))


def _F(sig3, q, c, phi, A, e):
    s = np.diag([-sig3, -sig3, -sig3 - q])
    P = -np.trace(s) / 3.0
    d = s + P * np.eye(3)
    J2 = 0.5 * np.sum(d * d)
    J3 = np.linalg.det(d)
    c3 = np.clip(1.5 * math.sqrt(3.0) * J3 / J2 ** 1.5, -1.0, 1.0)
    th = np.arccos(c3) / 3.0
    return -P * math.sin(phi) + math.sqrt(J2 * _K(th, e) ** 2 + A * A * math.sin(phi) ** 2) - c * math.cos(phi)


def reference_peak(sig3, c, phi, A, e):
    from scipy.optimize import brentq

    return brentq(lambda q: _F(sig3, q, c, phi, A, e), 1.0, 1e8, xtol=1e-6, rtol=1e-14)


def run(ctx):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from materials import library, point_driver
    from materials.fhwa import yield_function

    base = library.load("maize_inner_soil")
    c, phi, e = base["COH"], base["PHIMAX"], base["ECCEN"]
    n_steps = 150 if ctx.quick else 600
    rows = []
    for afac in (0.0, 0.1):
        A = afac * c / math.tan(phi)
        card = dict(base, AHYP=A, AN=0.0, DINT=0.0)
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
        plot = ctx.plot_path(f"B2_triaxial_inner_soil_AHYP{afac:g}.png")
        for k, s3 in enumerate(CONF):
            res = point_driver.triaxial(card, s3, 0.12, n_steps)
            qref = reference_peak(s3, c, phi, A, e)
            end = res.stress[-1]
            Fend = yield_function(end, math.sin(phi), math.cos(phi), c, A, e)
            scale = c + res.p[-1] * math.sin(phi)
            tag = f"AHYP={afac:g}·c·cotφ, σ3={s3 / 1e3:g} kPa"
            rows.append(compare("B2_triaxial", f"peak q vs root-find, {tag}", res.peak_q, qref, 5e-3,
                                unit="Pa", source=SOURCE, plots=[str(plot)],
                                note=f"driver unconverged steps {res.driver_unconverged}, "
                                     f"return unconverged {res.kernel_unconverged}"))
            rows.append(compare("B2_triaxial", f"root-find vs spec table, {tag}", qref, SPEC[afac][k], 5e-3,
                                unit="Pa", source=SOURCE, note="independent check of the spec author's number"))
            rows.append(compare("B2_triaxial", f"|F|/(c+P sinφ) at path end, {tag}", abs(Fend) / scale, 0.0, 1e-6,
                                relative=False, source=SOURCE))
            line, = ax1.plot(res.axial_strain * 100, res.q / 1e3, label=f"σ3 = {s3 / 1e3:g} kPa")
            ax1.axhline(qref / 1e3, ls="--", color=line.get_color(), lw=0.8)
            ax2.plot(res.p / 1e3, res.q / 1e3, color=line.get_color())
            ax2.plot([res.p[np.argmax(res.q)] / 1e3], [qref / 1e3], "o", mfc="none", color=line.get_color())
        pp = np.linspace(0, 200e3, 50)
        # meridian of F = 0 on θ = π/3 (K = 1, J₂ = q²/3): q = √3·√((P sinφ + c cosφ)² − A² sin²φ)
        q_mer = [math.sqrt(3.0) * math.sqrt(max((p * math.sin(phi) + c * math.cos(phi)) ** 2
                                                 - (A * math.sin(phi)) ** 2, 0.0)) for p in pp]
        ax2.plot(pp / 1e3, np.array(q_mer) / 1e3, "k:", lw=1, label="F = 0, θ = π/3")
        ax1.set_xlabel("axial strain (%)")
        ax1.set_ylabel("deviator q (kPa)")
        ax1.set_title(f"inner soil, AHYP = {afac:g}·c·cotφ (dashed: analytic peaks)")
        ax1.legend(fontsize=8)
        ax2.set_xlabel("p (kPa)")
        ax2.set_ylabel("q (kPa)")
        ax2.set_title("stress paths (circles: analytic peak)")
        ax2.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        plt.close(fig)
    # classic Mohr-Coulomb with the same c, φ
    mc = dict(model="mohr_coulomb", RO=base["RO"], GMOD=base["G"],
              RNU=(3 * base["K"] - 2 * base["G"]) / (2 * (3 * base["K"] + base["G"])), PHI=phi, CVAL=c)
    res = point_driver.unconfined(mc, 0.12, n_steps)
    ucs = 2 * c * math.cos(phi) / (1 - math.sin(phi))
    rows.append(compare("B2_triaxial", "classic Mohr-Coulomb UCS, same c and φ", res.peak_q, ucs, 1e-3, unit="Pa",
                        source="MATERIALS.md §2: UCS = 2c cosφ/(1 − sinφ)",
                        note=f"FHWA surface UCS {reference_peak(0.0, c, phi, 0.0, e) / 1e3:.2f} kPa is weaker "
                             f"than MC {ucs / 1e3:.2f} kPa (K = 1 on the compression meridian)"))
    return rows
