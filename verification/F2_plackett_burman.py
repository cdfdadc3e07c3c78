"""F2 — Plackett–Burman screening of the wheat root paper: main effects and contributions.

Data: ``verification/data/wheat_root_pb.csv`` (paper Tables 3–4: 9 factors, 12 factorial + 3 centre
runs). Run 14 misses one level in the source, so the loader refuses the table unless the row is
dropped explicitly; the rows below drop it and compare spgfem's effects, partial sums of squares
and contribution percentages (:func:`spgfem.calibrate.rsm.main_effects`) with an independent
statsmodels OLS / ``anova_lm(typ=3)`` computation to 1e-8.

Findings (measured here, stated in the report):

* Reconstruction of the published design. The 12-run PB design is orthogonal, which fixes the
  missing value of run 14: it is X3 = −1 (the only value that balances column X3; the source's
  tab layout also puts the blank in the X3 column). Column X7 is then still unbalanced (5 × +1,
  7 × −1): run 2's X7 is misprinted. Setting run 2 X7 = +1 is the only change that restores
  orthogonality, and with both corrections the nine effects equal the paper's Table 5 effect column
  to its printed digits (X7: 2.277 vs 2.28). Rows "paper effect X..." check that.
* Table 5's other columns are garbled: the SS of X3 (2.95) and X6 (7.7e-3) are swapped (E²·N/4 of
  X6's −0.99 is 2.95), the influence rates of X2 (4.07 %) and X6 (3.42 %) are swapped, and the
  influence rates are SS/72.4, which is larger than the total corrected SS of the 15 runs (62.03).
* Ranking: by its own effects (|−0.99| for X6 > 0.91 for X2) and by SS, the root shear modulus X2
  ranks 4th, behind the root-steel dynamic friction X6 — the paper's "shear modulus third" follows
  only from the swapped influence-rate entries. Bonding radius (1st) and bonding stiffness (2nd)
  are confirmed. With run 14 merely dropped (run 2 as printed) the design is no longer orthogonal
  and X2 falls to 8th; radius and stiffness stay 1st and 2nd.
* Steepest ascent (Table 6): the paper's path moves G, K, R_b by 1 MPa, 2 GN/m³, 0.05 mm a step,
  i.e. 0.5 : 0.444 : 0.4 PB-coded units (ratio to R_b 1.25 : 1.11 : 1); the steepest-ascent direction
  of the first-order fit of the (reconstructed) PB runs is b_X2 : b_X7 : b_X9 = 0.454 : 1.139 : 1.594
  (0.285 : 0.714 : 1). The paper's path is an equal-step path, not the gradient direction. Its choice of
  the BBD box from the path (the best level and its better neighbour, levels 2 and 3 → Table 7) is
  reproduced by :func:`spgfem.calibrate.rsm.ascent_box` (row "BBD box from Table 6").
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from verification import harness

TITLE = "Plackett-Burman (wheat root paper Tables 3-5): effects, SS, contributions vs statsmodels; ranking"
QUICK = True
SOURCE = "wheat-root-soil DEM calibration paper, Tables 3-5; independent reference: statsmodels OLS"
DATA = Path(__file__).with_name("data") / "wheat_root_pb.csv"
FACTORS = [f"X{i}" for i in range(1, 10)]
NAMES = {"X2": "root shear modulus", "X7": "bonding stiffness", "X9": "bonding radius",
         "X6": "root-steel dynamic friction"}
# Table 5, "Effect" column, as printed
PAPER_EFFECT = {"X1": -0.038, "X2": 0.91, "X3": 0.051, "X4": 0.24, "X5": 0.50, "X6": -0.99, "X7": 2.28,
                "X8": 0.59, "X9": 3.19}
TOL = 1e-8


def _half_unit(v: float) -> float:
    """Half a unit of the last printed digit of a Table 5 value (0.91 → 0.005, -0.038 → 0.0005)."""
    s = f"{v}".rstrip("0") if "." in f"{v}" else f"{v}"
    dec = len(s.split(".")[1]) if "." in s else 0
    return 0.5 * 10.0 ** (-max(dec, 2))


def independent(x, y):
    import pandas as pd
    import statsmodels.api as sm
    import statsmodels.formula.api as smf

    d = pd.DataFrame(x, columns=FACTORS)
    d["y"] = y
    m = smf.ols("y ~ " + " + ".join(FACTORS), d).fit()
    a3 = sm.stats.anova_lm(m, typ=3)
    return {"effect": 2.0 * m.params[FACTORS].values, "ss": a3.loc[FACTORS, "sum_sq"].values,
            "contribution": 100.0 * a3.loc[FACTORS, "sum_sq"].values / m.centered_tss,
            "p": a3.loc[FACTORS, "PR(>F)"].values}


def reconstructed(x_full_rows, runs):
    """The design as the paper analysed it (module docstring): run 14 X3 = −1, run 2 X7 = +1."""
    x = x_full_rows.copy()
    i2 = runs.index("2")
    x[i2, FACTORS.index("X7")] = 1.0
    return x


def run(ctx):
    from spgfem.calibrate import plots, rsm
    from spgfem.calibrate.table import load_design_table
    from spgfem.errors import UserError

    case = "F2_plackett_burman"
    try:
        import statsmodels  # noqa: F401
    except ImportError:
        return [harness.not_run(case, "statsmodels (the independent reference, a test extra) is not installed")]
    rows = []
    # 1. the incomplete row is refused unless dropped explicitly
    try:
        load_design_table(DATA, FACTORS, ["ultimate_shear_force_N"])
        refused = 0.0
    except UserError as exc:
        refused = 1.0 if "run 14" in str(exc) and "incomplete" in str(exc) else 0.0
    rows.append(harness.compare(case, "incomplete run 14 refused without drop_incomplete", refused, 1.0, 0.0,
                                relative=False, source=SOURCE, note="1 = refused with an error naming run 14"))
    t = load_design_table(DATA, FACTORS, ["ultimate_shear_force_N"], drop_incomplete=True)
    y = t.y["ultimate_shear_force_N"]
    eff = rsm.main_effects(t.x, y, FACTORS)
    by = {e.factor: e for e in eff}
    ref = independent(t.x, y)
    png = plots.pareto(eff, ctx.plot_path("F2_pareto_run14_dropped.png"),
                       title="F2 wheat PB (run 14 dropped): Pareto of effects")

    def diff(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-3)))

    for q, key in (("effects (9)", "effect"), ("partial sums of squares", "ss"),
                   ("contribution %", "contribution"), ("p-values", "p")):
        m = [getattr(by[f], {"effect": "effect", "ss": "ss", "contribution": "contribution", "p": "p"}[key])
             for f in FACTORS]
        rows.append(harness.compare(case, f"run 14 dropped: {q}", diff(m, ref[key]), 0.0, TOL, relative=False,
                                    source=SOURCE, note=f"max relative difference to statsmodels (dropped: {t.dropped})",
                                    plots=[str(png)]))
    # 2. the reconstructed design (run 14 X3 = −1 from orthogonality, run 2 X7 = +1) vs Table 5
    raw = [ln for ln in DATA.read_text().splitlines() if not ln.startswith("#")]
    header = raw[0].split(",")
    xs, ys, runs = [], [], []
    for ln in raw[1:]:
        c = dict(zip(header, ln.split(",")))
        vals = [c[f] for f in FACTORS]
        if c["run"] == "14":
            # printed in the source as 1 -1 _ -1 1 -1 1 1 -1: X3 is the blank
            vals = ["1", "-1", "-1", "-1", "1", "-1", "1", "1", "-1"]
        xs.append([float(v) for v in vals])
        ys.append(float(c["ultimate_shear_force_N"]))
        runs.append(c["run"])
    xr = reconstructed(np.array(xs), runs)
    fac = np.all(np.abs(xr) == 1, axis=1)
    orth = float(np.max(np.abs(xr[fac].T @ xr[fac] - fac.sum() * np.eye(9))))
    rows.append(harness.compare(case, "reconstructed design orthogonal: max |XᵀX − N·I|", orth, 0.0, 1e-12,
                                relative=False, source=SOURCE,
                                note="run 14 X3 = -1 (column balance), run 2 X7 = +1 (misprint in Table 4)"))
    effr = rsm.main_effects(xr, np.array(ys), FACTORS)
    byr = {e.factor: e for e in effr}
    png2 = plots.pareto(effr, ctx.plot_path("F2_pareto_reconstructed.png"),
                        title="F2 wheat PB (design as analysed by the paper): Pareto of effects")
    for f in FACTORS:
        rows.append(harness.compare(case, f"paper effect {f} (Table 5)", byr[f].effect, PAPER_EFFECT[f],
                                    _half_unit(PAPER_EFFECT[f]), relative=False, unit="N", source=SOURCE,
                                    note="tolerance: half a unit of the printed digit", plots=[str(png2)]))
    # the BBD box (Table 7) from the steepest-ascent table (Table 6)
    path = np.array([[6, 2, 0.25], [7, 4, 0.30], [8, 6, 0.35], [9, 8, 0.40], [10, 10, 0.45]])
    err = np.array([49.73, 9.73, 21.08, 41.81, 96.49])
    _, _, lo, hi = rsm.ascent_box(path, err)
    table7 = np.array([[7, 4, 0.30], [8, 6, 0.35]])
    rows.append(harness.compare(case, "BBD box from Table 6 (max |Δ| to Table 7 low/high levels)",
                                float(np.max(np.abs(np.vstack([lo, hi]) - table7))), 0.0, 1e-12, relative=False,
                                source=SOURCE, note="best path level and its better neighbour"))
    # 3. ranking (by partial SS) — the paper: bonding radius 1st, bonding stiffness 2nd
    for f, r_ref, note in (("X9", 1, "paper: 1st"), ("X7", 2, "paper: 2nd"),
                           ("X2", 4, "paper's text says 3rd; its own effect column (|-0.99| of X6 > 0.91) "
                                     "and the SS rank it 4th behind X6 (dynamic friction)")):
        for label, b in (("run 14 dropped", by), ("reconstructed", byr)):
            if f == "X2" and b is by:
                continue  # unbalanced (run 2 misprint kept, run 14 gone): X2 ranks 8th there, see docstring
            rows.append(harness.compare(case, f"rank of {f} {NAMES[f]} ({label})", b[f].rank, r_ref, 0.0,
                                        relative=False, source=SOURCE, note=note))
    return rows
