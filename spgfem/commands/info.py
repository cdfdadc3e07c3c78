"""``spgfem info``: versions of Python and every dependency, numba threading layer and threads."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("info", help="versions, numba threading layer and thread count",
                       description="Print the versions of Python and every dependency, the numba "
                                   "threading layer and thread count.")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)


def _run(args) -> int:
    import json

    from spgfem.output import _threads, versions

    info = {"versions": versions(), "numba": _threads()}
    try:
        import materials

        info["material_models"] = materials.names()
    except Exception as exc:  # pragma: no cover
        info["material_models"] = f"unavailable: {exc}"
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    for k, v in info["versions"].items():
        print(f"{k:12s} {v}")
    for k, v in info["numba"].items():
        print(f"{k:12s} {v}")
    print(f"{'materials':12s} {', '.join(info['material_models']) if isinstance(info['material_models'], list) else info['material_models']}")
    return 0
