"""``spgfem bench shear``: cost of the in-situ blade shear test and the projected time of a full stroke.

Issue #7's bar for the fine resolution: "run the first 10 mm of stroke, report wall time, steps,
particle-steps per second and peak memory, and the projected time of the full 150 mm stroke". This
benchmark runs :func:`spgfem.shear.run` for the first ``--stroke-mm`` (default 10) of cut depth —
or only ``--max-steps`` steps, when even that is too long — without VTU output, and reports:

* build_s (gmsh mesh or cache, SPG neighbour search, contact set-up, mass scaling), steps, the
  integrator's wall time, steps/s and particle-steps/s (particles × steps / integrator wall s),
  peak resident memory, the time step;
* the projection: t_full = (z_edge,0 + 150 mm) / v (the blade's start height above the ground
  plus the full stroke, at the simulated speed v), steps_full = t_full / Δt_mean, and
  projected_full_s = build_s + steps_full / (steps/s). It assumes the per-step cost of the
  measured part holds for the rest of the stroke (the contact set grows with depth; the kernel
  updates are periodic, so measure at least a few update intervals). steps/s and particle-steps/s
  are per second of the run loop (the summary's steps_per_second: outputs and checkpoints included).

Options: ``--site I|II|soil-only`` (default II), ``--resolution`` (default default), ``--speed`` (default
the case's, :func:`spgfem.shear.default_speed`: 0.25 m/s on site II's fine mesh),
``--stroke-mm``, ``--max-steps``, ``--cut-band-mm``, ``--out DIR`` (default a temporary directory),
``--full-stroke-mm`` (150). Not a test; the numbers depend on the machine and its load.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

MM = 1e-3


def measure(site: str, resolution: str, stroke_mm: float, max_steps: int | None, speed: float | None,
            cut_band_mm: float | None, out: Path, full_stroke_mm: float = 150.0) -> dict:
    from spgfem.shear import ShearConfig, run

    cfg = ShearConfig(site=site, resolution=resolution, speed=speed, stroke=stroke_mm * MM, vtu=False,
                      max_steps=max_steps, cut_band_size=None if cut_band_mm is None else cut_band_mm / 1000.0,
                      output_every=min(5.0, stroke_mm / 4.0) * MM,
                      energy_every=min(5.0, stroke_mm / 4.0) * MM / 10.0).validate()
    s = run(cfg, out, progress=True)
    steps = int(s["steps"])
    t = float(s["time"])
    dt_mean = t / steps if steps else float("nan")
    z0 = float(s["build"]["blade_start_edge_z"])
    speed = cfg.speed   # resolved by ShearConfig: the given one or the case's default
    t_full = (z0 + full_stroke_mm * MM) / speed
    steps_full = t_full / dt_mean
    sps = float(s["steps_per_second"])
    build_s = float(s["build"].get("build_seconds", float("nan")))
    depth = float(s["results"].get("final_depth_m", float("nan")))
    return {"bench": "shear", "site": site, "resolution": resolution, "speed_m_s": speed,
            "cut_band_mm": cut_band_mm, "status": s["status"], "counts": s["counts"],
            "build_s": round(build_s, 2), "mesh_s": round(float(s["build"].get("mesh_seconds", float("nan"))), 2),
            "steps": steps, "simulated_time_s": t, "blade_travel_mm": round(speed * t / MM, 3),
            "cut_depth_reached_mm": round(depth / MM, 3) if depth == depth else None,
            "dt_mean_s": dt_mean, "integrator_wall_s": round(float(s["integrator_wall_time_s"]), 2),
            "steps_per_second": round(sps, 4), "particle_steps_per_second": round(float(s["particle_steps_per_second"]), 1),
            "peak_rss_GiB": round(float(s["peak_rss_bytes"]) / 2 ** 30, 3), "threads": s.get("threads"),
            "projection": {"full_stroke_mm": full_stroke_mm, "t_full_s": t_full, "steps_full": int(round(steps_full)),
                           "projected_full_s": round(build_s + steps_full / sps, 1),
                           "projected_full_h": round((build_s + steps_full / sps) / 3600.0, 3)}}


def main(argv: list[str]) -> list[dict]:
    ap = argparse.ArgumentParser(prog="spgfem bench shear", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--site", choices=["I", "II", "soil-only"], default="II")
    ap.add_argument("--resolution", choices=["tiny", "coarse", "default", "fine"], default="default")
    ap.add_argument("--speed", type=float, default=None,
                    help="blade speed, m/s (default: the case's, spgfem.shear.default_speed)")
    ap.add_argument("--stroke-mm", type=float, default=10.0)
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--cut-band-mm", type=float, default=None)
    ap.add_argument("--full-stroke-mm", type=float, default=150.0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    if a.out is not None:
        return [measure(a.site, a.resolution, a.stroke_mm, a.max_steps, a.speed, a.cut_band_mm, a.out, a.full_stroke_mm)]
    with tempfile.TemporaryDirectory(prefix="spgfem-bench-shear-") as tmp:
        return [measure(a.site, a.resolution, a.stroke_mm, a.max_steps, a.speed, a.cut_band_mm, Path(tmp),
                        a.full_stroke_mm)]


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    for r in main(sys.argv[1:]):
        print(json.dumps(r))
