"""Material kernels: stress updates per second over a large batch of points.

For every registered model, ``--points`` (default 1 000 000) points are first loaded by six
random strain increments (so that part of them sit on their yield surface, with history), then
one benchmark increment is applied whose size is tuned (bisection on a 20 000-point sample) so
that about ``--plastic`` (default 30 %) of the points take a plastic step. The kernel call on all
points is timed ``--repeats`` times (state restored between calls, outside the timing; first
call excluded: compilation / warm-up) and the best rate is reported. Threads: ``--threads``
(default 2) via ``numba.set_num_threads``. The 1-minute load average is reported because the
machine may be shared.

Output: one dict per model ``{model, points, plastic_fraction, updates_per_second, threads,
repeats, chunksize, load_1min}``. Quick check: ``spgfem bench materials -- --points 20000 --repeats 2``.
"""
from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np


def _cards():
    from materials import library

    soil = library.load("maize_inner_soil")
    return {
        "elastic": dict(model="elastic", RO=2000.0, K=soil["K"], G=soil["G"]),
        "fhwa_soil": soil,
        "mohr_coulomb": dict(model="mohr_coulomb", RO=soil["RO"], GMOD=soil["G"], RNU=0.42, PHI=soil["PHIMAX"],
                             CVAL=soil["COH"], PSI=0.1),
        "plastic_kinematic": dict(library.load("maize_stem"), BETA=0.5),
        "isotropic_plastic": library.load("maize_root_level_1"),
        "rigid": library.load("blade_65Mn"),
    }


def _ystrain(valid, G):
    for k in ("COH", "CVAL", "SIGY"):
        if k in valid:
            return valid[k] / (2.0 * G)
    return 1e-3


def _incr(rng, n, scale):
    d = rng.normal(0.0, 1.0, (n, 6))
    d[:, 3:] *= 0.5
    d[:, :3] -= 0.3
    return d * scale


def main(argv: list[str]) -> list[dict]:
    ap = argparse.ArgumentParser(prog="spgfem bench materials", description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--plastic", type=float, default=0.30, help="target plastic fraction (default 0.30)")
    ap.add_argument("--model", action="append", help="only this model (repeatable)")
    ap.add_argument("--chunksize", type=int, default=0,
                    help="numba.set_parallel_chunksize for the prange loops (0 = numba's static split); "
                         "chunks balance the two threads when the machine is oversubscribed")
    a = ap.parse_args([x for x in argv if x != "--"])
    import numba

    import materials

    numba.set_num_threads(min(a.threads, numba.config.NUMBA_NUM_THREADS))
    numba.set_parallel_chunksize(a.chunksize)
    rng = np.random.default_rng(0)
    out = []
    for name, card in _cards().items():
        if a.model and name not in a.model:
            continue
        model, valid, params = materials.load_card(card)
        G = model.shear_modulus(valid)
        ys = _ystrain(valid, G)
        n = a.points
        stress = np.zeros((n, 6))
        hist = np.zeros((n, model.n_hist))
        diag = np.zeros((n, 3))
        spin = np.zeros((n, 3))
        amp = rng.uniform(0.05, 0.8, (n, 1))  # per-point preload amplitude: some inside, some on the surface
        for _ in range(6):
            model.kernel(stress, hist, _incr(rng, n, ys) * amp, spin, 1e-3, params, diag)
        base = _incr(rng, n, 1.0)
        # tune the increment size to the target plastic fraction on a sample
        m = min(n, 20000)
        lo, hi = 1e-4 * ys, 10.0 * ys
        scale = ys
        if model.name not in ("elastic", "rigid"):
            for _ in range(30):
                scale = math.sqrt(lo * hi)
                s_, h_, d_ = stress[:m].copy(), hist[:m].copy(), np.zeros((m, 3))
                model.kernel(s_, h_, base[:m] * scale, spin[:m], 1e-3, params, d_)
                f = float(np.mean(d_[:, 0] > 0))
                if abs(f - a.plastic) < 0.005:
                    break
                if f < a.plastic:
                    lo = scale
                else:
                    hi = scale
        deps = base * scale
        s0, h0 = stress.copy(), hist.copy()
        best = 0.0
        frac = 0.0
        for r in range(a.repeats + 1):
            stress[:] = s0
            hist[:] = h0
            t0 = time.perf_counter()
            model.kernel(stress, hist, deps, spin, 1e-3, params, diag)
            dt = time.perf_counter() - t0
            if r > 0:
                best = max(best, n / dt)
            frac = float(np.mean(diag[:, 0] > 0))
        out.append(dict(model=name, points=n, plastic_fraction=round(frac, 4), updates_per_second=round(best, 1),
                        threads=numba.get_num_threads(), repeats=a.repeats, chunksize=a.chunksize,
                        load_1min=round(os.getloadavg()[0], 2)))
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    for row in main(sys.argv[1:]):
        print(json.dumps(row))
