"""Resolution study: the maximum blade force at two or more mesh resolutions (VERIFICATION.md E4).

    python examples/shear_resolution_study.py [--site soil-only|I|II] [--resolutions coarse default]

Writes OUT/force_displacement_<site>_resolutions.png with the force and the shear stress of every
resolution. The soil-only study (the default) takes about 2 min for coarse and default and about
10 min more with fine on one thread; the composite (``--site II --resolutions default fine``) takes about
14 min for default and 1.5 h for fine on two cores.
"""
import argparse
from pathlib import Path

from spgfem.shear import ShearConfig, ShearRecord, plot_cases, run


def main(resolutions=("coarse", "default"), out="results/examples/resolution", site="soil-only", **kw):
    rows, recs, z0 = [], {}, {}
    for res in resolutions:
        d = Path(out) / f"{site}_{res}"
        s = run(ShearConfig(site=site, resolution=res, **kw), d)
        label = f"{res} ({s['counts']['particles']} particles)"
        recs[label] = ShearRecord.read_csv(d / "force_displacement.csv")
        z0[label] = s["inputs"]["blade_start_edge_z"]
        rows.append((res, s["counts"]["particles"], s["results"]["max_force_N"], s["run_wall_time_s"]))
        print(f"{res:8s} {s['counts']['particles']:7d} particles  max force {s['results']['max_force_N']:7.1f} N  "
              f"{s['run_wall_time_s']:.0f} s")
    plot_cases(recs, Path(out) / f"force_displacement_{site}_resolutions.png",
               title=f"in-situ shear, {site}: resolution study", edge_z0=z0)
    if rows[-2][2] == 0.0:
        raise SystemExit(f"site {site}, resolution {resolutions[-2]}: the blade met no material "
                         "(maximum force 0 N); run a longer stroke")
    change = abs(rows[-1][2] - rows[-2][2]) / abs(rows[-2][2])
    print(f"site {site}: change of the maximum force {resolutions[-2]} -> {resolutions[-1]}: "
          f"{100 * change:.1f} % (bar < 10 %)")
    return rows, change


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", choices=["soil-only", "I", "II"], default="soil-only")
    ap.add_argument("--resolutions", nargs="+", default=["coarse", "default"])
    ap.add_argument("--out", default="results/examples/resolution")
    a = ap.parse_args()
    if len(a.resolutions) < 2:
        ap.error(f"--resolutions: give at least two presets (got {a.resolutions})")
    main(tuple(a.resolutions), a.out, site=a.site)
