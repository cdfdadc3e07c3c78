"""Unconfined and triaxial (σ3 = 100 kPa) compression of a soil cylinder vs the material-point result.

    python examples/lab_compression.py [--out results/examples/lab_compression] [--tiny]

The same as ``spgfem lab compression --confinement-kpa 0 100``, from Python: a 39.1 mm × 80 mm SPG
cylinder (card mohr_coulomb, c = 10 kPa, φ = ψ = 30°) between frictionless platens, the cell
pressure as a follower pressure on the side; prints the peak deviator of each test next to the
material-point driver's value for the same card. ``--tiny`` (or SPGFEM_EXAMPLE_TINY=1) runs a
coarse, short version in seconds.
"""
import argparse
import os

from spgfem.lab import compression


def main(out="results/examples/lab_compression", tiny=False):
    kw = dict(n_across=4, n_z=8, axial_strain=0.01, vtu=False) if tiny else {}
    cfg = compression.Config(confinements=(0.0, 100e3), **kw)
    s = compression.run(cfg, out)
    for p in s["per_confinement"]:
        print(f"σ3 = {p['confinement_Pa'] / 1e3:5.0f} kPa: peak q = {p['peak_q_Pa'] / 1e3:7.2f} kPa, material point "
              f"{p['point_driver_peak_q_Pa'] / 1e3:7.2f} kPa ({100 * p['relative_error_vs_point_driver']:+.2f} %)")
    print(f"outputs in {out}")
    assert s["status"] == "completed"
    return s


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/examples/lab_compression")
    ap.add_argument("--tiny", action="store_true", help="coarse and short (also SPGFEM_EXAMPLE_TINY=1)")
    a = ap.parse_args()
    main(a.out, tiny=a.tiny or os.environ.get("SPGFEM_EXAMPLE_TINY") == "1")
