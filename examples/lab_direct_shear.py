"""Direct shear box of a Mohr–Coulomb soil at four normal loads: c and φ from the peak shear stresses.

    python examples/lab_direct_shear.py [--out results/examples/lab_direct_shear] [--tiny]

The same as ``spgfem lab direct_shear``, from Python: a 61.8 mm × 20 mm ring of SPG particles
(card mohr_coulomb, c = 10 kPa, φ = ψ = 30°) sheared at 50, 100, 200 and 300 kPa; prints the peak
per load and the fitted Mohr–Coulomb line with its standard errors. ``--tiny`` (or the environment
variable SPGFEM_EXAMPLE_TINY=1) runs a coarse, short version in seconds.
"""
import argparse
import math
import os

from spgfem.lab import direct_shear


def main(out="results/examples/lab_direct_shear", tiny=False):
    if tiny:
        cfg = direct_shear.Config(normal_stresses=(50e3, 100e3, 200e3), n_across=6, n_z=3,
                                  shear_displacement=1.5e-3, vtu=False)
    else:
        cfg = direct_shear.Config()   # the defaults: D 61.8 mm, H 20 mm, 50/100/200/300 kPa, 6 mm
    s = direct_shear.run(cfg, out)
    card = s["card"]
    for p in s["per_load"]:
        print(f"σn = {p['normal_stress_Pa'] / 1e3:5.0f} kPa: peak τ = {p['peak_shear_stress_Pa'] / 1e3:7.2f} kPa "
              f"at {p['peak_displacement_m'] * 1e3:.2f} mm")
    r = s["results"]
    print(f"fit: c = {r['c_Pa'] / 1e3:.2f} ± {r['c_se_Pa'] / 1e3:.2f} kPa, φ = {r['phi_deg']:.2f} ± {r['phi_se_deg']:.2f}° "
          f"(card: c = {card['CVAL'] / 1e3:g} kPa, φ = {math.degrees(card['PHI']):g}°); outputs in {out}")
    assert s["status"] == "completed"
    return s


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/examples/lab_direct_shear")
    ap.add_argument("--tiny", action="store_true", help="coarse and short (also SPGFEM_EXAMPLE_TINY=1)")
    a = ap.parse_args()
    main(a.out, tiny=a.tiny or os.environ.get("SPGFEM_EXAMPLE_TINY") == "1")
