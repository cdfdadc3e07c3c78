"""Pull-out of a maize root (level 4, d = 4 mm, 50 mm embedded) from a 100 mm soil box, as a user would run it.

    python examples/lab_pullout.py [--tiny] [--out DIR] [--c-kpa C]

Same as ``spgfem lab pullout``. ``--tiny`` (or SPGFEM_EXAMPLE_TINY=1): a small box, a short root
and a short stroke (for the tests). Prints the peak pull-out force next to π d L τ.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from spgfem.lab import pullout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true", default=os.environ.get("SPGFEM_EXAMPLE_TINY") == "1")
    ap.add_argument("--out", type=Path, default=Path("results/lab/example_pullout"))
    ap.add_argument("--c-kpa", type=float, default=None, help="soil cohesion, kPa (default: the card's 68.5)")
    args = ap.parse_args(argv)
    card = {} if args.c_kpa is None else {"CVAL": args.c_kpa * 1e3}
    cfg = pullout.Config(card=card)
    if args.tiny:
        cfg = pullout.Config(card=card, box_width=60e-3, box_depth=50e-3, embedded_length=20e-3, soil_size=20e-3,
                             root_size_factor=1.0, growth=1.0, stroke=0.3e-3, speed=0.05, samples=20, vtu=False)
    s = pullout.run(cfg, args.out, progress=not args.tiny)
    r = s["results"]
    print(f"peak pull-out force {r['peak_pullout_force_N']:.2f} N (lateral {r['peak_lateral_force_N']:.2f} N), "
          f"π d L τ = {r['bond_reference_N']:.2f} N with τ = {r['interface_strength_Pa'] / 1e3:.1f} kPa; "
          f"outputs in {args.out}")
    return s


if __name__ == "__main__":
    main()
