"""In-situ blade shear of soil only (the paper's control sample): blade force vs displacement.

    python examples/shear_soil_only.py [--resolution default] [--out results/examples/soil_only]

Compares the maximum force with the measured 200.1 N (primary paper §3.2).
"""
import argparse

from spgfem.shear import ShearConfig, run

MEASURED_MAX_N = 200.1


def main(resolution="default", out="results/examples/soil_only", **kw):
    cfg = ShearConfig(site="soil-only", resolution=resolution, **kw)
    s = run(cfg, out)
    r = s["results"]
    err = (r["max_force_N"] - MEASURED_MAX_N) / MEASURED_MAX_N
    print(f"max force {r['max_force_N']:.1f} N (measured {MEASURED_MAX_N} N, {100 * err:+.1f} %), "
          f"mean {r['mean_force_N']:.1f} N, outputs in {out}")
    assert r["max_force_N"] > 0 and s["status"] == "completed"
    return s


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", default="default")
    ap.add_argument("--out", default="results/examples/soil_only")
    a = ap.parse_args()
    main(a.resolution, a.out)
