"""Root shear test of a maize root (level 4, d = 4 mm) with the lab rig, as a user would run it.

    python examples/lab_root_shear.py [--tiny] [--out DIR]

Same as ``spgfem lab root_shear``: the root clamped over a 30 mm span, cut at mid-span by a rigid
4 mm plate. ``--tiny`` (or SPGFEM_EXAMPLE_TINY=1) runs a short coarse specimen (for the tests).
Prints the breaking force, the limit-analysis bracket [plastic collapse 8 M_p/(L − t/2), tensile
capacity 2 σ_max πd²/4] it must lie in, and the ratio to the double-shear estimate 2·SIGY/√3·πd²/4.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from spgfem.lab import root_shear


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true", default=os.environ.get("SPGFEM_EXAMPLE_TINY") == "1")
    ap.add_argument("--out", type=Path, default=Path("results/lab/example_root_shear"))
    args = ap.parse_args(argv)
    cfg = root_shear.Config()
    if args.tiny:  # short span, coarse mesh, short stroke: a few seconds
        cfg = root_shear.Config(length=12e-3, mesh_size=1.5e-3, cutter_thickness=3e-3, stroke=2e-3,
                                vtu=False, samples=40)
    s = root_shear.run(cfg, args.out, progress=not args.tiny)
    r = s["results"]
    print(f"breaking force {r['breaking_force_N']:.2f} N, bracket [{r['plastic_collapse_load_N']:.2f}, "
          f"{r['tensile_capacity_N']:.2f}] N, double-shear estimate "
          f"{r['double_shear_estimate_N']:.2f} N (ratio {r['ratio_to_double_shear']:.3f}), cut: {r['cut']}; "
          f"outputs in {args.out}")
    return s


if __name__ == "__main__":
    main()
