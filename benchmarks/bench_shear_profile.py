"""``spgfem bench shear_profile``: where the time of a blade-shear step goes.

Builds the case (``--site``, ``--resolution``), optionally loads a checkpoint of a run of the same
case (``--checkpoint DIR/checkpoint.npz``: the blade already in the soil, where contact, bond
failure and erosion cost most), runs ``--steps`` steps (default 60, i.e. four SPG reference updates
at the default interval of 15) and reports the wall time of each force provider's ``add_forces``
and ``post_step``, of the SPG part's reference update, bond check and bond breaking, of the
neighbour search and RK shape functions inside them, and of the selective-mass solve and
refactorisation — seconds and share of the measured loop, and the CPU seconds of the whole process
while each ran (``cpu_s``; ``cpu_s / s`` near 1 is serial work, near the thread count parallel).
``untimed`` is the loop's time outside the top-level timers (the integrator's own update, energies,
constraints). The timers wrap the methods (a few µs
per call); the numbers depend on the machine, its load and the numba thread count. Not a test.

Example (the figures of docs/shear.md, "Where a site II step goes")::

    spgfem shear --site II --out runs/II               # a run with checkpoints
    spgfem bench shear_profile --site II --checkpoint runs/II/checkpoint.npz --steps 120
"""
from __future__ import annotations

import argparse
import collections
import time


def _wrap(obj, method: str, key: str, totals: collections.Counter, cpu: collections.Counter) -> None:
    f = getattr(obj, method)

    def timed(*a, **k):
        t = time.perf_counter()
        c = time.process_time()
        try:
            return f(*a, **k)
        finally:
            totals[key] += time.perf_counter() - t
            cpu[key] += time.process_time() - c

    setattr(obj, method, timed)


def measure(site: str, resolution: str, steps: int, checkpoint_path: str | None, stem_fs: float | None,
            speed: float | None = None) -> dict:
    from spgfem import checkpoint
    from spgfem.integrator import Simulation, new_state
    from spgfem.shear import ShearConfig, build
    from spgfem.spg import rk

    kw = {} if stem_fs is None else {"stem_erosion_strain": stem_fs}
    if speed is not None:
        kw["speed"] = speed
    cfg = ShearConfig(site=site, resolution=resolution, vtu=False, **kw).validate()
    t0 = time.perf_counter()
    sm = build(cfg)
    build_s = time.perf_counter() - t0
    state = new_state(sm.model.X)
    sim = Simulation(state, sm.providers, sm.constraints, damping=cfg.damping, **sm.mass_scaling.simulation_kwargs())
    if checkpoint_path:
        checkpoint.load(sim, checkpoint_path, checkpoint.fingerprint(cfg.fingerprint_inputs()))
    totals: collections.Counter = collections.Counter()
    cpu: collections.Counter = collections.Counter()
    for p in sim.providers:
        _wrap(p, "add_forces", f"{p.name}.add_forces", totals, cpu)
        _wrap(p, "post_step", f"{p.name}.post_step", totals, cpu)
    soil = next((p for p in sim.providers if p.name == "inner_soil"), None)
    if soil is not None:
        for m in ("update_reference", "check_bonds", "break_entries"):
            _wrap(soil, m, f"inner_soil.{m}", totals, cpu)
        _wrap(rk, "neighbour_search", "spg.neighbour_search", totals, cpu)
        _wrap(rk, "compact_shape_functions", "spg.compact_shape_functions", totals, cpu)
    if sim.selective_mass is not None:
        for m in ("solve", "factorize", "quadratic"):
            _wrap(sim.selective_mass, m, f"selective_mass.{m}", totals, cpu)
    if sim.dynamic_mass is not None:
        _wrap(sim.dynamic_mass, "update", "dynamic_mass.update", totals, cpu)
    sim.step()  # compile / warm caches outside the measurement
    totals.clear()
    cpu.clear()
    start = state.step
    t0 = time.perf_counter()
    c0 = time.process_time()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t0
    wall_cpu = time.process_time() - c0
    nested = ("inner_soil.update_reference", "inner_soil.check_bonds", "inner_soil.break_entries", "spg.")
    top = [k for k in totals if not k.startswith(nested)]
    totals["untimed"] = wall - sum(totals[k] for k in top)
    cpu["untimed"] = wall_cpu - sum(cpu[k] for k in top)
    rows = {k: {"s": round(v, 3), "share": round(v / wall, 4), "cpu_s": round(cpu[k], 3)}
            for k, v in totals.most_common()}
    return {"bench": "shear_profile", "site": site, "resolution": resolution, "checkpoint": checkpoint_path,
            "first_step": start, "steps": steps, "build_s": round(build_s, 2), "wall_s": round(wall, 3), "cpu_s": round(wall_cpu, 3),
            "steps_per_second": round(steps / wall, 4), "counts": {"nodes": int(sm.model.n_nodes)},
            "note": "nested timers: the SPG sub-items are part of inner_soil.post_step / add_forces",
            "timers": rows}


def main(argv: list[str]) -> list[dict]:
    from spgfem.shear import RESOLUTIONS, SITES

    ap = argparse.ArgumentParser(prog="spgfem bench shear_profile", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--site", choices=list(SITES), default="II")
    ap.add_argument("--resolution", choices=list(RESOLUTIONS), default="default")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--checkpoint", default=None, help="checkpoint.npz of a run of the same case")
    ap.add_argument("--stem-fs", type=float, default=None, help="the run's stem erosion strain, if not the default")
    ap.add_argument("--speed", type=float, default=None,
                    help="the run's blade speed, m/s, if not the case's default (spgfem.shear.default_speed)")
    a = ap.parse_args(argv)
    if a.steps < 1:
        ap.error(f"--steps = {a.steps} must be ≥ 1")
    return [measure(a.site, a.resolution, a.steps, a.checkpoint, a.stem_fs, a.speed)]


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    for r in main(sys.argv[1:]):
        print(json.dumps(r))
