"""Speed study: the shear test at two simulated blade speeds — the quasi-static check (E3).

    python examples/shear_speed_study.py [--site soil-only|I|II] [--resolution default] [--speeds 0.25 0.5]

Loading-rate scaling is only valid while the force does not depend on the speed: the peak and mean
force of the two runs must differ by ≤ 10 % over their common displacement range
(spgfem.quasistatic.force_difference), and each run's KE/IE must stay ≤ 0.05. The default speeds
check the 0.5 m/s default of soil only and site II; site I's default is 0.25 m/s (0.5 m/s is not
quasi-static there), so check it with ``--speeds 0.125 0.25`` (about 3 h for the whole stroke;
docs/shear.md, *The default speed of each case*). Writes
OUT/force_displacement_<site>_speeds.png with the force and the shear stress of both runs. Soil
only takes about 2 min at the default mesh; site II (``--site II``) about 20 + 14 min on two cores.
"""
import argparse
from pathlib import Path

from spgfem.quasistatic import force_difference
from spgfem.shear import ShearConfig, ShearRecord, plot_cases, run


def main(resolution="default", out="results/examples/speed", speeds=(0.25, 0.5), site="soil-only", **kw):
    recs, arrays, z0 = {}, [], {}
    for v in speeds:
        d = Path(out) / f"{site}_v{v:g}"
        s = run(ShearConfig(site=site, resolution=resolution, speed=v, **kw), d)
        qs = s["quasi_static"]["energy_ratio"]
        label = f"{v:g} m/s (KE/IE max {qs.get('ke_ie_max', float('nan')):.3f})"
        recs[label] = ShearRecord.read_csv(d / "force_displacement.csv")
        arrays.append(recs[label].arrays())
        z0[label] = s["inputs"]["blade_start_edge_z"]
    plot_cases(recs, Path(out) / f"force_displacement_{site}_speeds.png",
               title=f"in-situ shear, {site}, {resolution}: speed study", edge_z0=z0)
    a, b = arrays
    if abs(a["force"]).max() == 0.0:   # the reference of the relative differences
        raise SystemExit(f"site {site}, {speeds[0]:g} m/s: the blade met no material (maximum force 0 N); "
                         "run a longer stroke")
    cmp = force_difference(a["displacement"], a["force"], b["displacement"], b["force"])
    print(f"site {site}: peak force {cmp['peak_a']:.1f} N vs {cmp['peak_b']:.1f} N ({100 * cmp['peak_diff']:.1f} %), "
          f"mean {cmp['mean_a']:.1f} vs {cmp['mean_b']:.1f} N ({100 * cmp['mean_diff']:.1f} %): "
          f"{'quasi-static' if cmp['passed'] else 'NOT quasi-static'} by the two-speed check")
    return cmp


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", choices=["soil-only", "I", "II"], default="soil-only")
    ap.add_argument("--resolution", default="default")
    ap.add_argument("--speeds", type=float, nargs=2, default=[0.25, 0.5])
    ap.add_argument("--out", default="results/examples/speed")
    a = ap.parse_args()
    main(a.resolution, a.out, tuple(a.speeds), site=a.site)
