"""Resolution study: soil-only maximum blade force at two mesh resolutions (VERIFICATION.md E4).

    python examples/shear_resolution_study.py [--resolutions coarse default]
"""
import argparse
from pathlib import Path

from spgfem.shear import ShearConfig, run


def main(resolutions=("coarse", "default"), out="results/examples/resolution", **kw):
    rows = []
    for res in resolutions:
        s = run(ShearConfig(site="soil-only", resolution=res, **kw), Path(out) / res)
        rows.append((res, s["counts"]["particles"], s["results"]["max_force_N"], s["run_wall_time_s"]))
        print(f"{res:8s} {s['counts']['particles']:7d} particles  max force {s['results']['max_force_N']:7.1f} N  "
              f"{s['run_wall_time_s']:.0f} s")
    change = abs(rows[-1][2] - rows[-2][2]) / abs(rows[-2][2])
    print(f"change of the maximum force {resolutions[-2]} -> {resolutions[-1]}: {100 * change:.1f} % (bar < 10 %)")
    return rows, change


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolutions", nargs="+", default=["coarse", "default"])
    ap.add_argument("--out", default="results/examples/resolution")
    a = ap.parse_args()
    main(tuple(a.resolutions), a.out)
