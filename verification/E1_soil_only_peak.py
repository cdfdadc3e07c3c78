"""E1 — soil-only in-situ shear: maximum blade force vs the measured 200.1 N (primary paper §3.2).

Reference: measured maximum vertical blade force 200.1 N (six repeats, soil only); LS-DYNA FEM–SPG
221.61 N (10.75 % error). Pass: within ±15 % of 200.1 N (VERIFICATION.md E1). The mean force is
reported (the paper gives only its 8.74 % error, not the measured mean).

Measured (2 threads, default mesh, 0.5 m/s): 224.7 N (+12.3 %), a pass of a mesh that is not
converged (fine 307.7 N, E4). With the length-scaled bond failure (``ShearConfig.bond_fs_length``
= the paper's spacing; an option, docs/shear.md) 188.8 N at default and 182.7 N fine at 0.5 m/s,
where the mean force levels off from 6 to 3.5 mm soil (2.5 mm +9.6 %); at 0.25 m/s 180.3 / 195.7 / 180.8 N at 6 /
5 / 4 mm soil (means within ±2.4 %). Its default mesh is rate dependent (165.0 N at 0.25 m/s, −17.5 %);
with a 6 mm refinement band along the cutting plane as well (``cut_band_size``) it is not: 188.1 N
at 0.5 m/s (−6.0 %), 191.0 N at 0.25 m/s (−4.5 %), fine with a 4 mm band 199.1 N (E4's rows).
"""
from __future__ import annotations

from verification import harness
from verification._shear_runs import resolution, shear_run

TITLE = "soil-only blade shear: max force vs measured 200.1 N (±15 %)"
QUICK = False
SOURCE = "maize-root-soil-FEM-SPG paper, Section 3.2 and Fig. 12 (measured 200.1 N; LS-DYNA 221.61 N)"


def run(ctx):
    import shutil
    from pathlib import Path

    s = shear_run(ctx, "soil-only")
    r = s["results"]
    png = Path(s.get("out_dir", ctx.out_dir)) / "force_displacement.png"
    plots = []
    if png.is_file():
        dst = ctx.plot_path("E1_soil_only_force_displacement.png")
        shutil.copyfile(png, dst)
        plots.append(str(dst))
    note = f"resolution {resolution()}; mean force {r['mean_force_N']:.1f} N; LS-DYNA reached 221.61 N"
    return [harness.compare("E1_soil_only_peak", "max blade force", r["max_force_N"], 200.1, 0.15,
                            unit="N", source=SOURCE, note=note, plots=plots)]
