"""Direct shear box with four embedded roots and its control: the root gain vs Wu–Waldron and the fibre bundle.

    python examples/lab_direct_shear_roots.py [--out results/examples/lab_direct_shear_roots] [--tiny]

The same as ``spgfem lab direct_shear --roots 4``, from Python: the 61.8 mm × 20 mm ring (card
mohr_coulomb, c = 10 kPa, φ = ψ = 30°) on a tetrahedral mesh with four vertical FEM roots of
1.0, 1.5, 2.0, 2.5 mm (card maize_root_level_8) crossing the shear plane and sharing nodes with the
SPG soil, sheared at 100 and 200 kPa; each load runs twice, with the roots and as the control (the
same mesh, the root tetrahedra given to the soil). Prints per load the peaks, the gain Δτ and the
references Δτ_FBM ≤ Δτ_WW. ``--tiny`` (or SPGFEM_EXAMPLE_TINY=1): two thick roots, a coarse mesh,
one load and a short stroke, in seconds.
"""
import argparse
import os

from spgfem.lab import direct_shear


def main(out="results/examples/lab_direct_shear_roots", tiny=False):
    if tiny:
        cfg = direct_shear.Config(roots=2, root_diameters=(2e-3, 3e-3), normal_stresses=(100e3,), soil_size=8e-3,
                                  shear_displacement=0.8e-3, n_output=12, vtu=False)
    else:  # the CLI defaults with roots: four roots, 100 and 200 kPa, 6 mm
        cfg = direct_shear.Config(roots=4, normal_stresses=direct_shear.ROOT_NORMAL_STRESSES)
    s = direct_shear.run(cfg, out)
    for g in s["root_reinforcement"]["per_load"]:
        print(f"σn = {g['normal_stress_Pa'] / 1e3:5.0f} kPa: peak τ roots {g['peak_tau_roots_Pa'] / 1e3:7.2f} kPa, "
              f"control {g['peak_tau_control_Pa'] / 1e3:7.2f} kPa, gain {g['gain_Pa'] / 1e3:6.2f} kPa "
              f"(fibre bundle {g['reference_gain_fibre_bundle_Pa'] / 1e3:.2f}, Wu–Waldron "
              f"{g['reference_gain_wu_waldron_Pa'] / 1e3:.2f} kPa)")
    print(f"outputs in {out}")
    assert s["status"] == "completed"
    return s


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/examples/lab_direct_shear_roots")
    ap.add_argument("--tiny", action="store_true", help="coarse and short (also SPGFEM_EXAMPLE_TINY=1)")
    a = ap.parse_args()
    main(a.out, tiny=a.tiny or os.environ.get("SPGFEM_EXAMPLE_TINY") == "1")
