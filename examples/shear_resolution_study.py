"""Resolution study: the maximum blade force at two or more mesh resolutions (VERIFICATION.md E4).

    python examples/shear_resolution_study.py [--site soil-only|I|II] [--resolutions coarse default]
                                              [--soil-sizes-mm 3.5 2.5] [--speed V]

Writes OUT/force_displacement_<site>_resolutions.png with the force and the shear stress of every
resolution. The soil-only study (the default) takes about 2 min for coarse and default and about
10 min more with fine on one thread; the composite (``--site II --resolutions default fine``) takes about
14 min for default and about 2.3 h for fine on two cores. Each run is at its case's default speed
(``spgfem.shear.default_speed``: 0.125 m/s for site I's coarse mesh; 0.25 m/s for the other coarse
meshes, site I's other meshes and site II's fine one, where 0.5 m/s is not quasi-static; 0.5 m/s on
the others); ``--speed V`` runs them all at V. ``--soil-sizes-mm`` continues the study beyond
the presets: the last preset again with the soil meshed at each given size (``ShearConfig.soil_size``;
soil only at 3.5 / 2.5 mm: 103 014 / 270 968 particles, about 10 / 37 min on two cores).
"""
import argparse
from pathlib import Path

from spgfem.commands.shear import default_out_name
from spgfem.shear import ShearConfig, ShearRecord, blade_force_parts, plot_cases, run


def main(resolutions=("coarse", "default"), out="results/examples/resolution", site="soil-only", soil_sizes_mm=(),
         **kw):
    rows, recs, z0 = [], {}, {}
    cfgs = [ShearConfig(site=site, resolution=res, **kw) for res in resolutions]
    cfgs += [ShearConfig(site=site, resolution=resolutions[-1], soil_size=h / 1000.0, **kw) for h in soil_sizes_mm]
    for cfg in cfgs:
        d = Path(out) / default_out_name(cfg)
        s = run(cfg, d)
        res = cfg.mesh_label
        label = f"{res} ({s['counts']['particles']} particles)"
        recs[label] = ShearRecord.read_csv(d / "force_displacement.csv")
        z0[label] = s["inputs"]["blade_start_edge_z"]
        rows.append((res, s["counts"]["particles"], s["results"]["max_force_N"], s["run_wall_time_s"]))
        parts = blade_force_parts(d)
        print(f"{res:18s} {cfg.speed:5g} m/s {s['counts']['particles']:7d} particles  max force {s['results']['max_force_N']:7.1f} N  "
              f"mean {s['results']['mean_force_N']:6.1f} N  friction {100 * parts['friction_share']:4.1f} % "
              f"(cut > 20 mm)  {s['run_wall_time_s']:.0f} s")
    plot_cases(recs, Path(out) / f"force_displacement_{site}_resolutions.png",
               title=f"in-situ shear, {site}: resolution study", edge_z0=z0)
    if rows[-2][2] == 0.0:
        raise SystemExit(f"site {site}, resolution {rows[-2][0]}: the blade met no material "
                         "(maximum force 0 N); run a longer stroke")
    change = abs(rows[-1][2] - rows[-2][2]) / abs(rows[-2][2])
    print(f"site {site}: change of the maximum force {rows[-2][0]} -> {rows[-1][0]}: "
          f"{100 * change:.1f} % (bar < 10 %)")
    return rows, change


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", choices=["soil-only", "I", "II"], default="soil-only")
    ap.add_argument("--resolutions", nargs="+", default=["coarse", "default"])
    ap.add_argument("--soil-sizes-mm", nargs="*", type=float, default=[],
                    help="then the last preset with the soil meshed at these sizes, mm (e.g. 3.5 2.5)")
    ap.add_argument("--speed", type=float, default=None,
                    help="blade speed of every run, m/s (default: each case's, spgfem.shear.default_speed)")
    ap.add_argument("--out", default="results/examples/resolution")
    a = ap.parse_args()
    if len(a.resolutions) + len(a.soil_sizes_mm) < 2:
        ap.error(f"--resolutions / --soil-sizes-mm: give at least two runs (got {a.resolutions}, {a.soil_sizes_mm})")
    main(tuple(a.resolutions), a.out, site=a.site, soil_sizes_mm=tuple(a.soil_sizes_mm),
         **({} if a.speed is None else {"speed": a.speed}))
