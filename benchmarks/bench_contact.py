"""``spgfem bench contact``: throughput of rigid-tool contact, particle contact and SDF construction.

* ``rigid_tool``: :meth:`RigidTool.add_forces` on a cubic lattice of N nodes (spacing h = 5 mm) with
  a box tool 10 h tall pressed into its top (about a third of the nodes in contact, friction on) —
  seconds per step and per node-step (every node of the group is tested each step);
* ``particle_contact``: two lattice blocks of N/2 particles each, facing across one plane at contact
  distance (the interface layers overlap by 1 % of h: one contact pair per interface particle),
  friction on; seconds per step of
  :meth:`ParticleContact.add_forces` (search excluded) and per neighbour search (``rebuild``);
* ``sdf_triangles_exact`` / ``sdf_triangles_narrow_band_4h``: :func:`sdf_from_triangles` of an
  icosphere (T triangles) on a grid of G samples, exact (winding number) and narrow band (4 grid
  steps, ray parity) — seconds and seconds per (sample × triangle).

Not a test. Options: ``--nodes N --steps K --quick`` (N = 20 000, 20 steps, small SDF).
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def _lattice(n, h, origin=(0.0, 0.0, 0.0)):
    m = max(2, int(round(n ** (1 / 3))))
    g = np.arange(m) * h
    X = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3) + np.asarray(origin)
    return X


def bench_rigid(n, steps):
    from spgfem.contact import ContactGroup, RigidTool, box_sdf
    from spgfem.providers import State

    h = 0.005
    X = _lattice(n, h)
    N = X.shape[0]
    top = X[:, 2].max()
    sdf = box_sdf((-h, -h, top + 1e-4), (X[:, 0].max() + h, X[:, 1].max() + h, top + 10 * h), h / 2)
    tool = RigidTool(sdf, [ContactGroup("all", np.arange(N), 1e7, h ** 3, fs=0.3)], velocity=(0, 0, -0.1),
                     max_depth_fraction=None)  # the tool is placed deep at once: throughput only
    st = State(X=X, u=np.zeros_like(X), v=np.zeros_like(X), mass=np.full(N, 1800 * h ** 3), dt=1e-5)
    tool.initialize(st)
    f = np.zeros_like(X)
    # move the tool to cover the upper half of the lattice
    st.t = 0.5 * (top + 1e-4) / 0.1
    tool.add_forces(st, f)
    tot = 0.0
    for _ in range(steps):
        f.fill(0.0)
        t0 = time.perf_counter()
        tool.add_forces(st, f)
        tot += time.perf_counter() - t0
    nc = int(tool.contact_mask().sum())
    return {"benchmark": "rigid_tool", "nodes": N, "contact_nodes": nc, "steps": steps,
            "seconds_per_step": tot / steps, "seconds_per_node_step": tot / steps / N}


def bench_particle(n, steps):
    from spgfem.contact import ParticleContact, ParticleGroup
    from spgfem.providers import State

    h = 0.005
    A = _lattice(n // 2, h)
    zc = A[:, 2].max() + 0.99 * h
    B = A + np.array([0.0, 0.0, zc])
    X = np.vstack([A, B])
    na = A.shape[0]
    N = X.shape[0]
    pc = ParticleContact([ParticleGroup("a", np.arange(na), h ** 3, 1e7),
                          ParticleGroup("b", np.arange(na, N), h ** 3, 1e7)], fs=0.3, rebuild_every=10 ** 9)
    st = State(X=X, u=np.zeros_like(X), v=np.zeros_like(X), mass=np.full(N, 1800 * h ** 3), dt=1e-5)
    t0 = time.perf_counter()
    pc.initialize(st)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    reps = 3
    for _ in range(reps):
        pc.rebuild(st)
    t_search = (time.perf_counter() - t0) / reps
    f = np.zeros_like(X)
    pc.add_forces(st, f)
    tot = 0.0
    for _ in range(steps):
        f.fill(0.0)
        t0 = time.perf_counter()
        pc.add_forces(st, f)
        tot += time.perf_counter() - t0
    return {"benchmark": "particle_contact", "particles": N, "candidate_pairs": int(pc.pi.size),
            "contact_pairs": int(pc.active.sum()), "steps": steps, "seconds_per_step": tot / steps,
            "seconds_per_search": t_search, "first_search_incl_load": t_first}


def bench_sdf(level, spacing):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_contact_sdf import icosphere  # the test helper builds the surface

    from spgfem.contact import sdf_from_triangles

    V, T = icosphere(0.05, level)
    sdf_from_triangles(V, T, 0.05, band=np.inf)  # warm-up: load the cached kernels
    sdf_from_triangles(V, T, 0.05, band=0.1)
    out = []
    for mode, band in (("exact", np.inf), ("narrow_band_4h", 4 * spacing)):
        t0 = time.perf_counter()
        g = sdf_from_triangles(V, T, spacing, band=band)
        dt = time.perf_counter() - t0
        G = int(np.prod(g.shape))
        out.append({"benchmark": f"sdf_triangles_{mode}", "triangles": int(T.shape[0]), "grid_samples": G,
                    "seconds": dt, "seconds_per_sample_triangle": dt / (G * T.shape[0])})
    return out


def main(argv: list[str]) -> list[dict]:
    ap = argparse.ArgumentParser(prog="spgfem bench contact", description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=200_000)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="20 000 nodes, 20 steps, small SDF")
    a = ap.parse_args(argv)
    n, steps = (20_000, 20) if a.quick else (a.nodes, a.steps)
    level, spacing = (2, 0.005) if a.quick else (4, 0.002)
    return [bench_rigid(n, steps), bench_particle(n, steps), *bench_sdf(level, spacing)]


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    for row in main(sys.argv[1:]):
        print(json.dumps(row))
