"""Speed study: the soil-only shear at two simulated blade speeds — the quasi-static check.

    python examples/shear_speed_study.py [--resolution default] [--speeds 0.25 0.5]

Loading-rate scaling is only valid while the force does not depend on the speed: the peak and mean
force of the two runs must differ by ≤ 10 % (spgfem.quasistatic.force_difference).
"""
import argparse
from pathlib import Path

from spgfem.quasistatic import force_difference
from spgfem.shear import ShearConfig, ShearRecord, run


def main(resolution="default", out="results/examples/speed", speeds=(0.25, 0.5), **kw):
    recs = []
    for v in speeds:
        d = Path(out) / f"v{v:g}"
        run(ShearConfig(site="soil-only", resolution=resolution, speed=v, **kw), d)
        recs.append(ShearRecord.read_csv(d / "force_displacement.csv").arrays())
    a, b = recs
    cmp = force_difference(a["displacement"], a["force"], b["displacement"], b["force"])
    print(f"peak force {cmp['peak_a']:.1f} N vs {cmp['peak_b']:.1f} N ({100 * cmp['peak_diff']:.1f} %), "
          f"mean {cmp['mean_a']:.1f} vs {cmp['mean_b']:.1f} N ({100 * cmp['mean_diff']:.1f} %): "
          f"{'quasi-static' if cmp['passed'] else 'NOT quasi-static'}")
    return cmp


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", default="default")
    ap.add_argument("--speeds", type=float, nargs=2, default=[0.25, 0.5])
    ap.add_argument("--out", default="results/examples/speed")
    a = ap.parse_args()
    main(a.resolution, a.out, tuple(a.speeds))
