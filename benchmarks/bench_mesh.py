"""``spgfem bench mesh``: wall time, counts and quality of the gmsh composite / soil-only builds.

Each row: case, resolution, levels, wall seconds (cache off), nodes, soil (SPG) nodes, cells per
part, min/mean dihedral angle and radius ratio of the inner soil. Not a test.

Options: ``--quick`` (soil-only coarse + a one-root composite: seconds); ``--case composite|soil-only``,
``--resolution coarse|default|fine``, ``--levels 1 2 ...``, ``--max-roots N``. The full Table-4
composite takes minutes (coarse measured 568 s on a shared 2-core machine).
"""
from __future__ import annotations

import argparse
import time


def _row(case, params):
    from geometry.mesh import build

    t0 = time.perf_counter()
    m = build(params, use_cache=False)
    wall = time.perf_counter() - t0
    q = m.quality
    soil = q["parts"]["inner_soil"]
    return {"bench": "mesh", "case": case, "resolution": params.resolution,
            "levels": list(params.levels) if params.levels else "all",
            "max_roots_per_level": params.max_roots_per_level, "wall_s": round(wall, 3),
            "nodes": q["n_nodes"], "soil_nodes": q["n_soil_nodes"], "inner_soil_nodes": q["n_inner_soil_nodes"],
            "cells": {k: len(c) for k, (_, c) in m.parts.items()},
            "inner_soil_min_dihedral_deg": soil["min_dihedral_deg"],
            "inner_soil_mean_min_dihedral_deg": soil["mean_min_dihedral_deg"],
            "inner_soil_min_radius_ratio": soil["min_radius_ratio"],
            "timings_s": {k: v for k, v in q.get("timings_s", {}).items() if isinstance(v, (int, float))}}


def main(argv: list[str]) -> list[dict]:
    from geometry.mesh import CompositeParams

    ap = argparse.ArgumentParser(prog="spgfem bench mesh")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--case", choices=["composite", "soil-only"], default="composite")
    ap.add_argument("--resolution", choices=["coarse", "default", "fine"], default="coarse")
    ap.add_argument("--levels", type=int, nargs="+", default=None)
    ap.add_argument("--max-roots", type=int, default=None)
    a = ap.parse_args(argv)
    if a.quick:
        return [_row("soil-only", CompositeParams(resolution="coarse", stubble=False)),
                _row("composite", CompositeParams(resolution="coarse", levels=(3,), max_roots_per_level=1))]
    p = CompositeParams(resolution=a.resolution, stubble=a.case == "composite",
                        levels=tuple(a.levels) if a.levels else None, max_roots_per_level=a.max_roots)
    return [_row(a.case, p)]


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    for r in main(sys.argv[1:]):
        print(json.dumps(r))
