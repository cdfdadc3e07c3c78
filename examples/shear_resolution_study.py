"""Resolution study: the maximum blade force at two or more mesh resolutions (VERIFICATION.md E4).

    python examples/shear_resolution_study.py [--site soil-only|I|II] [--resolutions coarse default]

The soil-only study (the default) takes a few minutes for coarse and default and about 10 min more
with fine on one thread; the composite (``--site II --resolutions default fine``) takes about
14 min for default and 1.5 h for fine on two cores.
"""
import argparse
from pathlib import Path

from spgfem.shear import ShearConfig, run


def main(resolutions=("coarse", "default"), out="results/examples/resolution", site="soil-only", **kw):
    rows = []
    for res in resolutions:
        s = run(ShearConfig(site=site, resolution=res, **kw), Path(out) / f"{site}_{res}")
        rows.append((res, s["counts"]["particles"], s["results"]["max_force_N"], s["run_wall_time_s"]))
        print(f"{res:8s} {s['counts']['particles']:7d} particles  max force {s['results']['max_force_N']:7.1f} N  "
              f"{s['run_wall_time_s']:.0f} s")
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
