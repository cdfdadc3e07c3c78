"""Root–soil composite sheared at site I (stem centre) and site II (40 mm off), as in the paper.

    python examples/shear_sites.py [--resolution default] [--out results/examples/sites]

Prints the peak shear stress and its depth at both sites, the peak once the stem no longer carries
the force and the peak with the stem's force subtracted (the paper omitted site I's stem-cutting
data, §3.2, two readings of it); the paper found site II >
site I and the peak at 100–150 mm (simulated 116 mm). Each site runs at its default speed
(``spgfem.shear.default_speed``): site I at 0.25 m/s, where the stem cut is quasi-static (about
1.5 h on two cores), site II at 0.5 m/s (about 13 min). Writes OUT/force_displacement_sites.png with both sites (and
the soil-only run of examples/shear_soil_only.py when it is there: OUT/../soil_only, its default).
"""
import argparse
import json
from pathlib import Path

from spgfem.shear import ShearConfig, ShearRecord, plot_cases, run


def main(resolution="default", out="results/examples/sites", sites=("I", "II"), **kw):
    res = {}
    for site in sites:
        s = run(ShearConfig(site=site, resolution=resolution, **kw), Path(out) / f"site_{site}")
        r = s["results"]
        res[site] = r
        print(f"site {site}: max force {r['max_force_N']:.1f} N, peak shear stress "
              f"{r['peak_shear_stress_Pa'] / 1e3:.1f} kPa at {r['peak_shear_stress_depth_m'] * 1e3:.0f} mm, "
              f"after the stem cut {r['peak_shear_stress_after_stem_Pa'] / 1e3:.1f} kPa at "
              f"{r['peak_shear_stress_after_stem_depth_m'] * 1e3:.0f} mm, without the stem's force "
              f"{r['peak_shear_stress_without_stem_Pa'] / 1e3:.1f} kPa at "
              f"{r['peak_shear_stress_without_stem_depth_m'] * 1e3:.0f} mm")
        assert s["status"] == "completed" or s["status"].startswith("stopped"), s["status"]
        assert s["counts"]["elements"] > 0
    recs, z0 = {}, {}
    dirs = {"soil only": Path(out).parent / "soil_only"} | {f"site {site}": Path(out) / f"site_{site}" for site in sites}
    for label, d in dirs.items():
        if (d / "force_displacement.csv").is_file():
            recs[label] = ShearRecord.read_csv(d / "force_displacement.csv")
            z0[label] = json.loads((d / "summary.json").read_text())["inputs"]["blade_start_edge_z"]
    plot_cases(recs, Path(out) / "force_displacement_sites.png", title=f"in-situ shear, {resolution} mesh", edge_z0=z0)
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", default="default")
    ap.add_argument("--out", default="results/examples/sites")
    a = ap.parse_args()
    main(a.resolution, a.out)
