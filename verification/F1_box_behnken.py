"""F1 — Box–Behnken of the wheat root paper: quadratic fit and ANOVA vs an independent OLS.

Data: ``verification/data/wheat_root_bbd.csv`` (paper Table 8, 17 runs; coded levels Table 7:
G 7/7.5/8 MPa, K 4/5/6 GN/m³, R_b 0.3/0.325/0.35 mm). spgfem's :func:`spgfem.calibrate.rsm.fit`
(numpy, eqs. R1–R5) is compared with statsmodels (formula OLS, ``anova_lm(typ=3)``,
``OLSInfluence.ess_press``, ``get_prediction().se_mean`` and a one-way ANOVA on the distinct
design points for pure error) to 1e-8 (relative for values > 1e-3, absolute below).

Finding recorded in the report (VERIFICATION.md F1): the paper's Table 9 and eq. (2) cannot be
reproduced from its Table 8. The full quadratic fit of Table 8 gives R² = 0.9115 (paper 0.9711 for
its *reduced* model); the corrected total SS of Table 8 is 2.846, not 3.50; and the paper's reduced
term set (G, K, R_b, G×R_b, K², R_b²) fitted to Table 8 gives R² = 0.879. Eq. (2) also lists G×K
where Table 9 lists K. The rows below therefore test against the independent computation only.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from verification import harness

TITLE = "Box-Behnken (wheat root paper Table 8): quadratic fit + ANOVA vs independent statsmodels OLS"
QUICK = True
SOURCE = ("wheat-root-soil DEM calibration paper, Tables 7-9 and eq. (2); independent reference: "
          "statsmodels OLS")
DATA = Path(__file__).with_name("data") / "wheat_root_bbd.csv"
TOL = 1e-8
PAPER_R2 = 0.9711
PAPER_SST = 3.50


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.maximum(np.abs(b), 1e-3)
    both_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    d = np.where(both_inf, 0.0, np.abs(a - b) / scale)
    return float(np.nanmax(d)) if d.size else 0.0


def independent(x, y):
    """The statsmodels computation (no spgfem code)."""
    import pandas as pd
    import statsmodels.api as sm
    import statsmodels.formula.api as smf

    d = pd.DataFrame({"xa": x[:, 0], "xb": x[:, 1], "xc": x[:, 2], "y": y})
    formula = "y ~ xa + xb + xc + xa:xb + xa:xc + xb:xc + I(xa**2) + I(xb**2) + I(xc**2)"
    m = smf.ols(formula, d).fit()
    a3 = sm.stats.anova_lm(m, typ=3)
    names = ["xa", "xb", "xc", "xa:xb", "xa:xc", "xb:xc", "I(xa ** 2)", "I(xb ** 2)", "I(xc ** 2)"]
    d["pt"] = [f"{a}_{b}_{c}" for a, b, c in x]
    sat = smf.ols("y ~ C(pt)", d).fit()
    ss_pe = float(sat.ssr)
    df_pe = float(sat.df_resid)
    ss_lof = float(m.ssr) - ss_pe
    df_lof = float(m.df_resid) - df_pe
    infl = m.get_influence()
    se_mean = m.get_prediction().se_mean
    ap = (m.fittedvalues.max() - m.fittedvalues.min()) / np.sqrt(np.mean(se_mean ** 2))
    return {
        "coef": m.params.values,
        "ss_terms": a3.loc[names, "sum_sq"].values,
        "f_terms": a3.loc[names, "F"].values,
        "p_terms": a3.loc[names, "PR(>F)"].values,
        "ss_model": float(m.ess), "f_model": float(m.fvalue), "p_model": float(m.f_pvalue),
        "ss_resid": float(m.ssr), "r2": float(m.rsquared), "r2_adj": float(m.rsquared_adj),
        "r2_pred": 1.0 - float(infl.ess_press) / float(m.centered_tss),
        "adeq_precision": float(ap), "ss_lof": ss_lof, "df_lof": df_lof, "ss_pe": ss_pe, "df_pe": df_pe,
        "sst": float(m.centered_tss),
    }


def load():
    from spgfem.calibrate.design import Factor, to_coded
    from spgfem.calibrate.table import load_design_table

    cols = ["shear_modulus_MPa", "bond_stiffness_GN_m3", "bond_radius_mm"]
    t = load_design_table(DATA, cols, ["ultimate_shear_force_N"])
    factors = [Factor("G", 7.0, 8.0, "MPa"), Factor("K", 4.0, 6.0, "GN/m3"), Factor("R_b", 0.30, 0.35, "mm")]
    x = np.round(to_coded(t.x, factors), 12)
    return factors, x, t.y["ultimate_shear_force_N"]


def run(ctx):
    from spgfem.calibrate import plots, rsm

    case = "F1_box_behnken"
    try:
        import statsmodels  # noqa: F401
    except ImportError:
        return [harness.not_run(case, "statsmodels (the independent reference, a test extra) is not installed")]
    factors, x, y = load()
    f = rsm.fit(x, y, "quadratic", ["A", "B", "C"], "F_R")
    ref = independent(x, y)
    A = f.anova_dict()
    tn = ["A", "B", "C", "A*B", "A*C", "B*C", "A^2", "B^2", "C^2"]
    # statsmodels orders the coefficients as its formula: Intercept, A, B, C, A:B, A:C, B:C, A², B², C²
    coef = np.array([f.coef[f.term_names.index(n)] for n in ["Intercept"] + tn])
    png1 = plots.predicted_vs_actual(y, f.fitted, ctx.plot_path("F1_predicted_vs_simulated.png"),
                                     label="ultimate shear force [N]",
                                     title="F1 wheat BBD: full quadratic, predicted vs simulated")
    png2 = plots.contour(f, 0, 2, factors, ctx.plot_path("F1_surface_G_Rb.png"))
    plots_ = [str(png1), str(png2)]
    rows = []

    def row(q, m, r, note=""):
        rows.append(harness.compare(case, q, _rel(m, r), 0.0, TOL, relative=False, source=SOURCE,
                                    note=note or "max relative difference to statsmodels", plots=plots_))

    row("coefficients (10)", coef, ref["coef"])
    row("term sum of squares (Type III)", [A[n].ss for n in tn], ref["ss_terms"])
    row("term F", [A[n].f for n in tn], ref["f_terms"])
    row("term p", [A[n].p for n in tn], ref["p_terms"])
    row("model SS, F, p", [A["Model"].ss, A["Model"].f, A["Model"].p], [ref["ss_model"], ref["f_model"], ref["p_model"]])
    row("residual SS", A["Residual"].ss, ref["ss_resid"])
    row("R²", f.r2, ref["r2"],
        note=f"full quadratic R² = {f.r2:.4f}; the paper's 0.9711 (reduced model) is not reproducible from Table 8")
    row("adjusted R²", f.r2_adj, ref["r2_adj"])
    row("predicted R² (PRESS)", f.r2_pred, ref["r2_pred"])
    row("adequate precision", f.adeq_precision, ref["adeq_precision"])
    lof = A["Lack of fit"]
    pe = A["Pure error"]
    row("lack of fit SS, df; pure error SS, df", [lof.ss, lof.df, pe.ss, pe.df],
        [ref["ss_lof"], ref["df_lof"], ref["ss_pe"], ref["df_pe"]],
        note="pure error is 0 (the 5 centre runs are identical, 3.55 N): the LOF F test is undefined")
    # the paper's reduced model term set fitted to Table 8, vs statsmodels
    import statsmodels.formula.api as smf
    import pandas as pd

    fr = rsm.fit(x, y, ["A", "B", "C", "A*C", "B^2", "C^2"], ["A", "B", "C"], "F_R")
    d = pd.DataFrame({"xa": x[:, 0], "xb": x[:, 1], "xc": x[:, 2], "y": y})
    mr = smf.ols("y ~ xa + xb + xc + xa:xc + I(xb**2) + I(xc**2)", d).fit()
    row("paper's reduced term set (Table 9): R²", fr.r2, mr.rsquared,
        note=(f"Table 9 terms refitted to Table 8: R² = {fr.r2:.4f}, adj {fr.r2_adj:.4f}, AP "
              f"{fr.adeq_precision:.3f} vs the paper's 0.9711 / 0.9486 / 21.786; corrected total SS of "
              f"Table 8 = {f.ss_total:.4f} vs Table 9's {PAPER_SST} — the paper's ANOVA does not follow "
              "from its Table 8"))
    return rows
