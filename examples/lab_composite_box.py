"""The wheat root paper's 250 × 250 × 200 mm root–soil sample cut by a blade through the middle, as a user would run it.

    python examples/lab_composite_box.py [--tiny] [--out DIR] [--seed N] [--count N]

Same as ``spgfem lab composite_box``: a seeded random fibrous root system (FEM roots sharing nodes
with the SPG soil). ``--tiny`` (or SPGFEM_EXAMPLE_TINY=1): two roots, very coarse soil, a short
stroke (for the tests). Prints the maximum blade force, how many root arms slip, and the root-gain estimates
(:func:`spgfem.lab.composite_box.anchorage`).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from spgfem.lab import composite_box


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tiny", action="store_true", default=os.environ.get("SPGFEM_EXAMPLE_TINY") == "1")
    ap.add_argument("--out", type=Path, default=Path("results/lab/example_composite_box"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=composite_box.Config.root_count)
    args = ap.parse_args(argv)
    cfg = composite_box.Config(seed=args.seed, root_count=args.count)
    if args.tiny:
        cfg = composite_box.Config(seed=args.seed, root_count=2, soil_size=50e-3, stroke=8e-3, dt_target=6e-5,
                                   samples=10, vtu=False)
    s = composite_box.run(cfg, args.out, progress=not args.tiny)
    r = s["results"]
    print(f"max blade force {r['max_force_N']:.1f} N; {r['root_n_cut_roots']} roots in the cut, "
          f"{r['root_slipping_arms']} of {r['root_arms']} arms slip rather than break; root-gain estimates "
          f"ΔF_seq {r['root_blade_sequence_N']:.1f} N (roots met in turn), ΔF_sum {r['root_blade_sum_N']:.1f} N"
          + ("; blade force per root it touches: " + ", ".join(f"{i}: {x['max_force_N']:.1f} N"
                                                            for i, x in r["root_contact"].items())
             if r["root_contact"] else "") + f"; outputs in {args.out}")
    return s


if __name__ == "__main__":
    main()
