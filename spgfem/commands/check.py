"""``spgfem check CASE.toml``: validate a case file and print the parsed case with units."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("check", help="validate a case file and print it with units",
                       description="Validate a TOML case file (unknown keys, ranges, materials, "
                                   "mesh) and print the parsed case with units. Exit 2 on error.")
    p.add_argument("case", type=Path, help="case file (TOML)")
    p.add_argument("--no-mesh", action="store_true", help="do not load the mesh / build the model")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from spgfem import case as casemod

    c = casemod.load(args.case)
    print(c.describe())
    if not args.no_mesh:
        from spgfem.run_case import build_model

        model = build_model(c)
        s = model.summary()
        print(f"[model] {s['nodes']} nodes")
        for name, p in s["parts"].items():
            print(f"  part {name}: {p['kind']}, {p['cells']} {p['cell_type']} cells, {p['nodes']} nodes, {p['material']}")
        for name, n in s["node_sets"].items():
            print(f"  node set {name}: {n} nodes")
    print("OK")
    return 0
