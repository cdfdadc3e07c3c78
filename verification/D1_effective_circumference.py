"""D — geometry and the effective circumference (primary paper Section 3.3.2, Eq. (8), Fig. 16).

C_e = C·d_b1/D at 10 mm depth intervals, on the stubble rebuilt from Table 4 by
:mod:`geometry.stubble` (the paper's CAD is not available). Rows:

1. depth of the maximum of C within ±10 mm of the paper's 50 mm (VERIFICATION.md D);
2. variation (max − min)/mean of C from 120 mm on (to 170 mm; the root tips are at 180 mm) < 20 %;
3. the paper's own C(50 mm) = 1030.466 mm equals π·Σ count·d of Table 4 (the evidence that the
   paper's C sums normal (circular) root sections, which is the C used in rows 1–2) — 0.01 %;
4. the normalisation the paper's numbers follow: D = C·d_b1/C_e from its three published values
   at 50 mm vs 100 mm (1 %); the stated D = 200 mm is off by a factor 2;
5. geometric horizontal slice of the triangulated root tubes vs the analytic ellipse-perimeter
   estimate (Ramanujan), at the depths where every crossing root is straight and no section overlaps
   another or the stem: 0.1 %
   (64-gon rings underestimate a circle by π²/(6·64²) = 0.04 %).

C_max and its difference from 1030.466 mm, d_b1 and C_e at the peak, and the slice's own peak are
in the notes. The horizontal slice (the definition as worded) peaks at 10 mm: Table-4 levels 1–2
leave the stem almost horizontally (79°, 85.5°) just below the surface, where their horizontal
sections are long ellipses.
"""
from __future__ import annotations

import math

import numpy as np

from verification import harness

TITLE = "D: effective circumference C(z), C_e = C·d_b1/D of the Table-4 stubble (paper Fig. 16)"
QUICK = True
SOURCE = ("primary paper (maize-root-soil-FEM-SPG) Section 3.3.2, Eq. (8), Fig. 16: C(50 mm) = 1030.466 mm, "
          "C_e = 607.480 mm, d_b1 = 58.592 mm; C peaks at 50 mm and stabilises from 120 mm")
CASE = "D1_effective_circumference"


def run(ctx):
    from geometry import circumference as circ
    from geometry.stubble import StubbleParams, build_stubble
    from geometry.traits import load_traits

    traits = load_traits()
    stubble = build_stubble(traits)
    depths = np.arange(10.0, 171.0, 10.0)
    tab = circ.circumference_profile(stubble, depths)
    csv_path = tab.write_csv(ctx.plot_path("D1_circumference.csv"))
    png = str(circ.plot_profile(tab, ctx.plot_path("D1_circumference.png")))
    i = int(np.argmax(tab.C_mm))
    cmax = float(tab.C_mm[i])
    note_peak = (f"C_max = {cmax:.1f} mm at {tab.peak_depth_mm:g} mm ({100 * (cmax / circ.PAPER_C_PEAK_MM - 1):+.1f} % vs "
                 f"1030.466); d_b1 = {tab.d_b1_mm[i]:.1f} mm (paper 58.592); C_e = {tab.Ce_mm(100.0)[i]:.1f} mm "
                 f"(D=100) / {tab.Ce_mm(200.0)[i]:.1f} mm (D=200) (paper 607.480); horizontal-slice C peaks at "
                 f"{tab.slice_peak_depth_mm:g} mm ({tab.C_slice_mm.max():.1f} mm); table {csv_path.name}")
    rows = [harness.compare(CASE, "depth of max C", tab.peak_depth_mm, circ.PAPER_PEAK_DEPTH_MM, 10.0,
                            relative=False, unit="mm", source=SOURCE, note=note_peak, plots=[png])]
    deep = tab.C_mm[depths >= circ.PAPER_STABLE_FROM_MM]
    var = float((deep.max() - deep.min()) / deep.mean())
    rows.append(harness.compare(CASE, "C variation (max-min)/mean, 120-170 mm", var, 0.20, 0.20, relative=False,
                                source=SOURCE, mode="le",
                                note=f"C from {deep.max():.1f} to {deep.min():.1f} mm (taper {stubble.params.taper:g})"))
    table_c = math.pi * sum(l.count * l.diameter for l in traits.levels) / 1e-3
    rows.append(harness.compare(CASE, "pi*sum(count*d) of Table 4 vs paper C(50 mm)", table_c,
                                circ.PAPER_C_PEAK_MM, 1e-4, unit="mm", source=SOURCE,
                                note="the paper's C sums circular (normal) sections of the Table-4 diameters"))
    D_implied = circ.PAPER_C_PEAK_MM * circ.PAPER_DB1_PEAK_MM / circ.PAPER_CE_PEAK_MM
    rows.append(harness.compare(CASE, "D implied by the paper's C, d_b1, C_e at 50 mm", D_implied, 100.0, 0.01,
                                unit="mm", source=SOURCE,
                                note=f"stated D = 200 mm is off by {100 * (D_implied / 200 - 1):+.1f} %: the numbers follow D = radius"))
    # slice vs ellipse where every crossing root is straight (straight-root variant: tight bends)
    straight = build_stubble(traits, StubbleParams(bend_radius=2e-3))
    tab_s = circ.circumference_profile(straight, np.arange(60.0, 171.0, 10.0))
    ok = ~tab_s.on_arc & (tab_s.C_ellipse_mm > 0) & (tab_s.excluded_mm == 0.0)
    errs = np.abs(tab_s.C_slice_mm[ok] / tab_s.C_ellipse_mm[ok] - 1.0)
    rows.append(harness.compare(CASE, "horizontal slice vs ellipse estimate, max rel. diff", float(errs.max()), 0.0,
                                1e-3, relative=False, source="analytic: ellipse a = rho/cos(phi), b = rho; Ramanujan II",
                                note=f"{int(ok.sum())} depths 60-170 mm, straight-root variant (bend radius 2 mm)"))
    return rows
