"""``spgfem bench spg``: throughput of the full SPG step, numba kernels vs scipy.sparse + numpy.

A block of ~100 000 particles (cubic lattice jittered by ±10 % of the spacing, seeded), dilation
1.5, cubic box support, elastic material (RO 1800 kg/m³, E 1e7 Pa, ν 0.3), η default. One step =
strain gather (F, Δε, Ω, stabilisation residual), material update (Jaumann), P = V⁰ det F σ F⁻ᵀ,
force gather Gᵀ P + (I − S)ᵀ W (I − S) d. Timed over ``--steps`` steps (default 200) for
:meth:`SPGPart.add_forces` and, on the SAME operator arrays, for the same step written with
scipy.sparse CSR products (transposes built once) and vectorised numpy. Both give the same force
(``max_force_rel_diff``). Scaling: seconds per particle-step of the numba step at 25k, 100k, 400k.

Not a test. Options: ``--particles N --steps K --scaling N1,N2,.. --quick`` (20k particles, 20
steps, scaling 5k/10k/20k).
"""
from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np


CARD = {"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.3}


def make_part(n_target: int, seed: int = 7, card: dict | None = None):
    from spgfem.spg import SPGOptions, SPGPart
    from spgfem.spg.particles import lattice_hex_mesh

    m = max(3, int(round(n_target ** (1.0 / 3.0))))
    X, cells = lattice_hex_mesh(m, m, m, 1.0, 1.0, 1.0, jitter=0.1, seed=seed)
    t0 = time.perf_counter()
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", card or CARD,
                   SPGOptions(dilation=1.5, kernel_shape="cubic_box"), name="bench")
    return X, part, time.perf_counter() - t0


def _state(X, seed=1):
    from spgfem.providers import State

    rng = np.random.default_rng(seed)
    n = X.shape[0]
    h = 1.0 / (round(n ** (1 / 3)) - 1)
    st = State(X=X, u=np.zeros((n, 3)), v=1e-4 * h * rng.standard_normal((n, 3)), mass=np.zeros(n), dt=1.0)
    return st


def time_numba(X, part, steps):
    st = _state(X)
    f = np.zeros_like(X)
    part.initialize(st)
    part.add_forces(st, f)  # warm-up (compilation is cached, first call loads it)
    tot = 0.0
    best = float("inf")
    for _ in range(steps):
        st.u += st.dt * st.v
        f.fill(0.0)
        t0 = time.perf_counter()
        part.add_forces(st, f)
        dt = time.perf_counter() - t0
        tot += dt
        best = min(best, dt)
    time_numba.best = best
    return tot / steps, f


class ScipyStep:
    """The same step as :meth:`SPGPart.add_forces`, with scipy.sparse CSR products + numpy."""

    def __init__(self, part):
        import scipy.sparse as sp

        S, Gx, Gy, Gz = part.matrices()
        self.S, self.G = S, (Gx, Gy, Gz)
        self.ST = S.T.tocsr()
        self.GT = tuple(g.T.tocsr() for g in self.G)
        self.part = part
        n = part.n
        self.u_prev = np.zeros((n, 3))
        self.u_ref = np.zeros((n, 3))
        self.stress = np.zeros((n, 3, 3))
        self.K, self.Gm = part.K_bulk, part.G_shear
        self.V0, self.W, self.ids = part.V0, part.W, part.node_ids
        self._sp = sp
        self.elastic = part.model.name == "elastic"
        if not self.elastic:  # other materials: the same numba kernel on Voigt arrays
            self.sv = np.zeros((n, 6))
            self.hist = np.zeros_like(part.hist)
            self.diag = np.zeros_like(part.diag)

    def step(self, u_glob, f):
        u = u_glob[self.ids]
        d = u - self.u_ref
        du = u - self.u_prev
        grad = np.stack([g @ d for g in self.G], axis=2)        # (n, i, k)
        dH = np.stack([g @ du for g in self.G], axis=2)
        F = grad + np.eye(3)
        Fm = F - 0.5 * dH
        Ldt = np.einsum("nij,njk->nik", dH, np.linalg.inv(Fm))
        deps = 0.5 * (Ldt + Ldt.transpose(0, 2, 1))
        Om = 0.5 * (Ldt - Ldt.transpose(0, 2, 1))
        s = self.stress
        if self.elastic:
            s += np.einsum("nij,njk->nik", Om, s) - np.einsum("nij,njk->nik", s, Om)
            tr = np.trace(deps, axis1=1, axis2=2)
            s += (self.K - 2.0 * self.Gm / 3.0) * tr[:, None, None] * np.eye(3) + 2.0 * self.Gm * deps
        else:
            iv = ([0, 1, 2, 0, 1, 2], [0, 1, 2, 1, 2, 0])
            dv = np.ascontiguousarray(deps[:, iv[0], iv[1]])
            wv = np.ascontiguousarray(Om[:, [0, 1, 2], [1, 2, 0]])
            self.part.kernel(self.sv, self.hist, dv, wv, 1.0, self.part.params, self.diag)
            s[:, iv[0], iv[1]] = self.sv
            s[:, iv[1], iv[0]] = self.sv
        J = np.linalg.det(F)
        P = (self.V0 * J)[:, None, None] * np.einsum("nij,nkj->nik", s, np.linalg.inv(F))
        g = sum(self.GT[k] @ P[:, :, k] for k in range(3))
        r = d - self.S @ d
        w = self.W[:, None] * r
        fs = w - self.ST @ w
        f[self.ids] -= g + fs
        self.u_prev[:] = u


def time_scipy(X, part, steps):
    st = _state(X)
    f = np.zeros_like(X)
    ss = ScipyStep(part)
    tot = 0.0
    for _ in range(steps):
        st.u += st.dt * st.v
        f.fill(0.0)
        t0 = time.perf_counter()
        ss.step(st.u, f)
        tot += time.perf_counter() - t0
    return tot / steps, f


def main(argv: list[str]) -> list[dict]:
    import numba

    ap = argparse.ArgumentParser(prog="spgfem bench spg", description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--scaling", default="25000,100000,400000", help="comma list of particle counts")
    ap.add_argument("--scaling-steps", type=int, default=50)
    ap.add_argument("--quick", action="store_true", help="20k particles, 20 steps, scaling 5k,10k,20k")
    ap.add_argument("--material", default="elastic",
                    help="'elastic' (default) or a card of materials.library, e.g. maize_inner_soil (fhwa_soil)")
    a = ap.parse_args(argv)
    card = CARD
    if a.material != "elastic":
        from materials import library

        card = library.load(a.material)
    if a.quick:
        a.particles, a.steps, a.scaling, a.scaling_steps = 20_000, 20, "5000,10000,20000", 10
    X, part, t_build = make_part(a.particles, card=card)
    n = part.n
    t_nb, f_nb = time_numba(X, part, a.steps)
    t_nb_best = time_numba.best
    t_sp, f_sp = time_scipy(X, part, a.steps)
    nthreads = numba.get_num_threads()
    t_1 = float("nan")
    if nthreads > 1:  # the same step on one thread (a loaded, shared machine can favour it)
        numba.set_num_threads(1)
        t_1, _ = time_numba(X, part, max(a.steps // 4, 5))
        numba.set_num_threads(nthreads)
    diff = float(np.abs(f_nb - f_sp).max() / max(np.abs(f_sp).max(), 1e-300))
    scaling = []
    for ns in [int(s) for s in a.scaling.split(",") if s.strip()]:
        if ns == a.particles:
            scaling.append({"particles": n, "seconds_per_particle_step": t_nb / n})
            continue
        Xs, ps, _ = make_part(ns, card=card)
        ts, _ = time_numba(Xs, ps, a.scaling_steps)
        scaling.append({"particles": ps.n, "seconds_per_particle_step": ts / ps.n})
        del Xs, ps
    spps = [s["seconds_per_particle_step"] for s in scaling]
    mean_spps = float(np.mean(spps)) if spps else float("nan")
    return [{
        "benchmark": "spg_step",
        "material": card["model"] if a.material == "elastic" else f"{card['model']} ({a.material})",
        "particles": int(n),
        "neighbors_mean": float(part.ops.nnz / n),
        "steps": int(a.steps),
        "build_seconds": float(t_build),
        "step_seconds": float(t_nb),
        "step_seconds_min": float(t_nb_best),
        "scipy_step_seconds": float(t_sp),
        "speedup_vs_scipy": float(t_sp / t_nb),
        "particle_steps_per_second": float(n / t_nb),
        "scipy_particle_steps_per_second": float(n / t_sp),
        "step_seconds_1thread": float(t_1),
        "operator_bytes_per_particle": float(part.operator_bytes_per_particle()),
        "max_force_rel_diff": diff,
        "peak_rss_bytes": int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024),
        "threads": int(numba.get_num_threads()),
        "scaling": scaling,
        "scaling_spread": float(max(abs(s / mean_spps - 1.0) for s in spps)) if spps else float("nan"),
        "load_average_1min": float(os.getloadavg()[0]),
    }]


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    for r in main(sys.argv[1:]):
        print(json.dumps(r))
