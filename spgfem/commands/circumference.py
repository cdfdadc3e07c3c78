"""``spgfem circumference``: effective circumference C(z), C_e = C·d_b1/D of a stubble (paper Fig. 16)."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("circumference", help="branching-root circumference C(z) and C_e = C*d_b1/D vs depth",
                       description="Slice the stubble rebuilt from a traits table by horizontal planes: total "
                                   "root circumference C, outermost root distance d_b1 and the effective "
                                   "circumference C_e = C*d_b1/D for D = 200 and 100 mm (primary paper Eq. 8, "
                                   "Fig. 16). Writes circumference.csv and circumference.png.")
    p.add_argument("--traits", type=Path, default=None, help="traits CSV (default: the paper's Table 4)")
    p.add_argument("--depths", type=float, nargs="+", default=None,
                   help="depths in mm (default 10, 20, ..., 170)")
    p.add_argument("--out", type=Path, default=Path("results") / "circumference", help="output directory")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from spgfem.errors import UserError

    from geometry import circumference as circ
    from geometry.stubble import build_stubble
    from geometry.traits import TraitsError, load_traits

    try:
        st = build_stubble(load_traits(args.traits))
        tab = circ.circumference_profile(st, args.depths)
    except (TraitsError, ValueError) as exc:
        raise UserError(str(exc)) from None
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = tab.write_csv(args.out / "circumference.csv")
    png = circ.plot_profile(tab, args.out / "circumference.png")
    print(f"{'depth_mm':>8s} {'C_mm':>9s} {'d_b1_mm':>8s} {'Ce_D200':>8s} {'Ce_D100':>8s} {'C_slice':>9s}")
    for i, d in enumerate(tab.depth_mm):
        print(f"{d:8.1f} {tab.C_mm[i]:9.2f} {tab.d_b1_mm[i]:8.2f} {tab.Ce_mm(200)[i]:8.2f} {tab.Ce_mm(100)[i]:8.2f} "
              f"{tab.C_slice_mm[i]:9.2f}")
    print(f"max C = {tab.C_mm.max():.2f} mm at {tab.peak_depth_mm:g} mm (paper: 1030.466 mm at 50 mm)")
    print(f"wrote {csv_path} and {png}")
    return 0
