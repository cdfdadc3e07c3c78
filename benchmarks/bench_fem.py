"""FEM solids: P1 tet element-steps per second (isotropic_plastic) and the coupled SPG + FEM step.

1. ``--elements`` (default 200 000) P1 tets (Kuhn split of a box, 1 mm cells) with the maize root
   level-4 card (isotropic_plastic, primary paper Table 4), stretched along x by a prescribed
   velocity on the x = L face (x = 0 fixed) so that the elements load elastically then yield.
   The explicit central-difference loop runs ``--steps`` steps (after ``--warmup`` untimed steps:
   compilation and first touch); the FEM provider's time (add_forces + post_step) gives
   ``tet_steps_per_second`` = elements × steps / seconds; the whole step (integrator included) gives
   ``tet_steps_per_second_with_integrator``.
2. Coupled: a box whose x < a part is an SPG soil part (``--particles``, default ≈ 50 000 particles,
   SPG defaults) and whose x ≥ a part is an FEM part (``--coupled-elements``, default ≈ 100 000 tets)
   sharing the interface nodes (one global node array: no coupling code); soil card: elastic with
   the inner-soil moduli. ``coupled_step_seconds`` is the mean wall time of one step,
   ``coupled_split`` the seconds per step of each provider and of the integrator's own work.

Threads: ``--threads`` (default 2) via ``numba.set_num_threads``; threading layer
``--threading-layer`` (default ``workqueue`` unless NUMBA_THREADING_LAYER is set): measured on the
shared 2-core machine at load ≈ 7, 206 856 tets, 2 threads: workqueue 3.64–3.68 M tet-steps/s, omp
(numba's default pick when TBB is absent) 2.0–2.6 M — the OpenMP barrier suffers more from
oversubscription. The 1-minute load average and the layer used are reported. Quick check:
``spgfem bench fem -- --quick``.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np


class Timed:
    """Delegating provider wrapper that times add_forces and post_step (s, accumulated)."""

    def __init__(self, p):
        self.p = p
        self.name = p.name
        self.energy_kind = p.energy_kind
        self.t_forces = 0.0
        self.t_post = 0.0

    def __getattr__(self, k):
        return getattr(self.p, k)

    def add_forces(self, state, f):
        t0 = time.perf_counter()
        self.p.add_forces(state, f)
        self.t_forces += time.perf_counter() - t0

    def post_step(self, state):
        t0 = time.perf_counter()
        self.p.post_step(state)
        self.t_post += time.perf_counter() - t0

    @property
    def seconds(self):
        return self.t_forces + self.t_post

    def reset(self):
        self.t_forces = self.t_post = 0.0


def _grid_for(n_tets: int, ratio=(2.0, 1.0, 1.0)) -> tuple[int, int, int]:
    cubes = n_tets / 6.0
    s = (cubes / (ratio[0] * ratio[1] * ratio[2])) ** (1 / 3)
    return tuple(max(1, int(round(r * s))) for r in ratio)


def fem_only(n_tets: int, steps: int, warmup: int) -> dict:
    import materials.library as lib
    from spgfem.fem import FEMPart
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import box_mesh
    from spgfem.providers import FixedComponents, PrescribedVelocity

    div = _grid_for(n_tets)
    h = 1e-3
    X, cells, faces = box_mesh(tuple(d * h for d in div), div, cell_type="tetra")
    part = Timed(FEMPart(X, cells, "tetra", lib.load("maize_root_level_4"), name="root"))
    L = div[0] * h
    st = new_state(X)
    fix = np.unique(faces["xmin"][1])
    pull = np.unique(faces["xmax"][1])
    # strain rate chosen so that the bar yields (ε_y ≈ 2.5 %) within the timed window
    dt_est = part.p.stable_dt() * 0.9
    rate = 0.05 / ((steps + warmup) * dt_est)
    sim = Simulation(st, [part], [FixedComponents(fix), PrescribedVelocity(pull, (rate * L, None, None))],
                     tssfac=0.9, dt_update_interval=1)
    sim.run(n_steps=warmup)
    part.reset()
    t0 = time.perf_counter()
    sim.run(n_steps=steps)
    wall = time.perf_counter() - t0
    ne = part.p.n_el
    plastic = float(np.mean(part.p.hist[:, 0] > 0))
    return {"elements": ne, "steps": steps, "fem_seconds": part.seconds, "step_seconds": wall / steps,
            "tet_steps_per_second": ne * steps / part.seconds,
            "tet_steps_per_second_with_integrator": ne * steps / wall, "plastic_fraction_end": plastic}


def coupled(n_particles: int, n_tets: int, steps: int, warmup: int) -> dict:
    import materials.library as lib
    from spgfem.fem import FEMPart
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import box_mesh
    from spgfem.providers import FixedComponents, PrescribedVelocity
    from spgfem.spg import SPGOptions, SPGPart

    m = max(2, int(round(n_particles ** (1 / 3))) - 1)   # SPG block: (m+1)³ nodes
    layers = max(1, int(round(n_tets / (6 * m * m))))     # FEM block: m × m × layers cubes
    h = 1e-3
    div = (m + layers, m, m)
    X, cells, faces = box_mesh(tuple(d * h for d in div), div, cell_type="tetra")
    xc = X[cells].mean(axis=1)[:, 0]
    cs, cf = cells[xc < m * h], cells[xc >= m * h]
    soil = lib.load("maize_inner_soil")
    soil_el = {"model": "elastic", "RO": soil["RO"], "K": soil["K"], "G": soil["G"]}
    t_build = time.perf_counter()
    spg = Timed(SPGPart(X, np.unique(cs), cs, "tetra", soil_el, SPGOptions(), name="soil"))
    t_spg_build = time.perf_counter() - t_build
    fem = Timed(FEMPart(X, cf, "tetra", lib.load("maize_root_level_4"), name="root"))
    shared = np.intersect1d(spg.p.node_ids, fem.p.node_ids).size
    st = new_state(X)
    fix = np.unique(faces["xmin"][1])
    pull = np.unique(faces["xmax"][1])
    sim = Simulation(st, [spg, fem], [FixedComponents(fix), PrescribedVelocity(pull, (0.05, None, None), 1e-4)],
                     tssfac=0.9)
    sim.run(n_steps=warmup)
    spg.reset()
    fem.reset()
    t0 = time.perf_counter()
    sim.run(n_steps=steps)
    wall = time.perf_counter() - t0
    split = {"soil (SPG)": spg.seconds / steps, "root (FEM)": fem.seconds / steps,
             "integrator and constraints": (wall - spg.seconds - fem.seconds) / steps}
    return {"particles": int(spg.p.n), "coupled_elements": int(fem.p.n_el), "shared_nodes": int(shared),
            "coupled_step_seconds": wall / steps, "coupled_split": split, "spg_build_seconds": t_spg_build}


def main(argv: list[str]) -> list[dict]:
    ap = argparse.ArgumentParser(prog="spgfem bench fem", description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=200_000)
    ap.add_argument("--particles", type=int, default=50_000)
    ap.add_argument("--coupled-elements", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--no-coupled", action="store_true", help="skip the coupled SPG + FEM step")
    ap.add_argument("--threading-layer", default=None,
                    help="numba threading layer (default: workqueue unless NUMBA_THREADING_LAYER is set)")
    ap.add_argument("--quick", action="store_true", help="small sizes (20 000 tets, 5 000 particles, 20 steps)")
    a = ap.parse_args([x for x in argv if x != "--"])
    if a.quick:
        a.elements, a.particles, a.coupled_elements, a.steps = 20_000, 5_000, 10_000, 20
    import numba

    layer = a.threading_layer or os.environ.get("NUMBA_THREADING_LAYER") or "workqueue"
    numba.config.THREADING_LAYER = layer  # effective only before the first parallel kernel runs
    numba.set_num_threads(min(a.threads, numba.config.NUMBA_NUM_THREADS))
    out = fem_only(a.elements, a.steps, a.warmup)
    out["threads"] = numba.get_num_threads()
    out["threading_layer"] = numba.threading_layer()
    if not a.no_coupled:
        out.update(coupled(a.particles, a.coupled_elements, max(10, a.steps // 2), a.warmup))
    try:
        out["load_1min"] = os.getloadavg()[0]
    except OSError:
        out["load_1min"] = None
    out["material"] = "isotropic_plastic (maize_root_level_4)"
    return [out]


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    for row in main(sys.argv[1:]):
        print(json.dumps(row))
