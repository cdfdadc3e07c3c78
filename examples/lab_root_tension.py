"""Root tension test of a maize root (level 4, d = 4 mm) with the lab rig, as a user would run it.

    python examples/lab_root_tension.py [--tiny] [--out DIR]

Same as ``spgfem lab root_tension``. ``--tiny`` (or SPGFEM_EXAMPLE_TINY=1) runs a short, coarse
specimen in a few seconds (for the tests). Prints the breaking force next to strength × area.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from spgfem.lab import root_tension


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true", default=os.environ.get("SPGFEM_EXAMPLE_TINY") == "1")
    ap.add_argument("--out", type=Path, default=Path("results/lab/example_root_tension"))
    args = ap.parse_args(argv)
    cfg = root_tension.Config()                       # level-4 maize root, d = 4 mm, L = 40 mm
    if args.tiny:
        cfg = root_tension.Config(length=12e-3, mesh_size=1.5e-3, vtu=False, samples=60)
    s = root_tension.run(cfg, args.out, progress=not args.tiny)
    r = s["results"]
    print(f"breaking force {r['breaking_force_N']:.2f} N, SIGY x A0 = {r['reference_strength_area_N']:.2f} N "
          f"(ratio {r['ratio_to_reference']:.3f}), broken: {r['broken']}; outputs in {args.out}")
    return s


if __name__ == "__main__":
    main()
