"""Re-analysis of the wheat root paper's Box–Behnken study (Tables 7–9, eq. 2) with spgfem.calibrate.

What it does, as a user would: load Table 8 (``verification/data/wheat_root_bbd.csv``), fit the full
quadratic and the backward-eliminated surface, print the ANOVA, then search the BBD box for
parameters that give the measured ultimate shear force of a wheat root, 3.70 N (the paper's three
repeat simulations, 3.725/3.72/3.74 N, are 0.68/0.54/1.08 % off, hence 3.70 N), and compare with
the paper's optimum G = 7.96 MPa, K = 4.13 GN/m³, R_b = 0.32 mm.

One target and three factors leave a two-dimensional set of exact solutions: the optimiser
returns many distinct optima with desirability 1, the paper's point being one choice among them.

Run:  python examples/calibration_wheat_bbd.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from spgfem.calibrate import rsm  # noqa: E402
from spgfem.calibrate.design import Factor, to_actual, to_coded  # noqa: E402
from spgfem.calibrate.table import load_design_table  # noqa: E402

DATA = ROOT / "verification" / "data" / "wheat_root_bbd.csv"
FACTORS = [Factor("G", 7.0, 8.0, "MPa"), Factor("K", 4.0, 6.0, "GN/m3"), Factor("R_b", 0.30, 0.35, "mm")]
TARGET_N = 3.70
PAPER_OPTIMUM = [7.96, 4.13, 0.32]
# eq. (2) of the paper, coded units: F = 3.58 − 0.11 G + 0.60 R_b − 0.14 G K − 0.20 G R_b + 0.12 K² + 0.18 R_b²
EQ2 = {(0, 0, 0): 3.58, (1, 0, 0): -0.11, (0, 0, 1): 0.60, (1, 1, 0): -0.14, (1, 0, 1): -0.20,
       (0, 2, 0): 0.12, (0, 0, 2): 0.18}


def eq2(xc) -> np.ndarray:
    terms = list(EQ2)
    return rsm.model_matrix(xc, terms) @ np.array([EQ2[t] for t in terms])


def main() -> dict:
    t = load_design_table(DATA, ["shear_modulus_MPa", "bond_stiffness_GN_m3", "bond_radius_mm"],
                          ["ultimate_shear_force_N"])
    x = to_coded(t.x, FACTORS)
    y = t.y["ultimate_shear_force_N"]
    full = rsm.fit(x, y, "quadratic", ["G", "K", "R"], "F_R")
    red, removed = rsm.backward_eliminate(x, y, "quadratic", ["G", "K", "R"], "F_R", alpha=0.10)
    print("full quadratic:", full.equation())
    print(f"  R² = {full.r2:.4f}, adj. {full.r2_adj:.4f}, pred. {full.r2_pred:.4f}, AP {full.adeq_precision:.3f}"
          f"  (paper, Table 9: 0.9711 / 0.9486 / —  / 21.786)")
    print("backward elimination (alpha 0.10, hierarchical): removed", removed)
    print("  ", red.equation(), f" R² = {red.r2:.4f}")
    for r in red.anova:
        print(f"    {r.source:12s} SS {r.ss:9.5f} df {r.df:2d}" + (f"  F {r.f:8.3f}  p {r.p:.4g}" if r.f is not None else ""))
    goal = rsm.default_limits(rsm.Goal("F_R", target=TARGET_N), y)
    opt = rsm.optimise({"F_R": red}, [goal], 3, restarts=30, seed=1)
    print(f"{len(opt)} distinct optima with desirability > 0 for F_R = {TARGET_N} N; the first five:")
    for o in opt[:5]:
        a = to_actual(o.coded[None, :], FACTORS)[0]
        print(f"    G = {a[0]:.3f} MPa, K = {a[1]:.3f} GN/m3, R_b = {a[2]:.4f} mm: D = {o.desirability:.4f}, "
              f"F_R = {o.predicted['F_R']:.4f} N")
    pc = to_coded(np.array([PAPER_OPTIMUM]), FACTORS)
    at_paper = {"Table 8 full quadratic": float(full.predict(pc)[0]),
                "Table 8 reduced": float(red.predict(pc)[0]), "paper eq. (2)": float(eq2(pc)[0])}
    print("at the paper's optimum (7.96 MPa, 4.13 GN/m3, 0.32 mm):",
          ", ".join(f"{k}: {v:.4f} N" for k, v in at_paper.items()), "(paper's repeat runs: 3.72-3.74 N)")
    return {"full": full, "reduced": red, "optima": opt, "at_paper": at_paper}


if __name__ == "__main__":
    main()
