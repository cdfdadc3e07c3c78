"""Root–soil composite sheared at site I (stem centre) and site II (40 mm off), as in the paper.

    python examples/shear_sites.py [--resolution default] [--out results/examples/sites]

Prints the peak shear stress and its depth at both sites; the paper found site II > site I and the
peak at 100–150 mm (simulated 116 mm).
"""
import argparse
from pathlib import Path

from spgfem.shear import ShearConfig, run


def main(resolution="default", out="results/examples/sites", sites=("I", "II"), **kw):
    res = {}
    for site in sites:
        s = run(ShearConfig(site=site, resolution=resolution, **kw), Path(out) / f"site_{site}")
        r = s["results"]
        res[site] = r
        print(f"site {site}: max force {r['max_force_N']:.1f} N, peak shear stress "
              f"{r['peak_shear_stress_Pa'] / 1e3:.1f} kPa at {r['peak_shear_stress_depth_m'] * 1e3:.0f} mm")
        assert s["status"] == "completed" or s["status"].startswith("stopped"), s["status"]
        assert s["counts"]["elements"] > 0
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", default="default")
    ap.add_argument("--out", default="results/examples/sites")
    a = ap.parse_args()
    main(a.resolution, a.out)
