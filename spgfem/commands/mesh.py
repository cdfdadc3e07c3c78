"""``spgfem mesh``: build the root–soil composite (or soil-only) mesh, write VTU, print the report."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("mesh", help="build the composite / soil-only mesh with gmsh, write VTU + quality report",
                       description="Build the maize root-soil composite mesh (gmsh OpenCASCADE, conformal "
                                   "stubble-soil interface, outer soil box) or the soil-only control, write it "
                                   "as VTU and print counts and quality per part. The mesh is cached on disk "
                                   "keyed by its parameters.")
    p.add_argument("case", choices=["composite", "soil-only"], help="composite (stubble + soil) or soil-only")
    p.add_argument("--resolution", choices=["coarse", "default", "fine"], default="default")
    p.add_argument("--traits", type=Path, default=None, help="traits CSV (default: the paper's Table 4)")
    p.add_argument("--levels", type=int, nargs="+", default=None, help="keep only these root levels")
    p.add_argument("--no-outer", action="store_true", help="omit the outer soil box")
    p.add_argument("--outside-soil", choices=["refuse", "clip"], default="refuse",
                   help="a root leaving the soil cylinder: refuse (default) or clip with a warning")
    p.add_argument("--seed", type=int, default=1, help="gmsh Mesh.RandomSeed")
    p.add_argument("--threads", type=int, default=1, help="gmsh threads (default 1: reproducible; >1 is not)")
    p.add_argument("--out", type=Path, default=Path("results") / "mesh", help="output directory")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="mesh cache (default $SPGFEM_CACHE_DIR/meshes or ~/.cache/spgfem/meshes)")
    p.add_argument("--no-cache", action="store_true", help="always remesh")
    p.add_argument("--verbose", action="store_true", help="show gmsh's log")
    p.set_defaults(func=_run)


def _run(args) -> int:
    import json
    import warnings

    from spgfem.errors import UserError

    from geometry.mesh import CompositeParams, MeshError, build, report
    from geometry.traits import TraitsError

    try:
        params = CompositeParams(resolution=args.resolution, stubble=args.case == "composite",
                                 traits_path=str(args.traits) if args.traits else None,
                                 levels=tuple(args.levels) if args.levels else None, outer=not args.no_outer,
                                 outside_soil=args.outside_soil, seed=args.seed, threads=args.threads,
                                 verbose=args.verbose)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = build(params, cache_dir=args.cache_dir, use_cache=not args.no_cache)
        for w in caught:
            print(f"warning: {w.message}")
    except (MeshError, TraitsError) as exc:
        raise UserError(str(exc)) from None
    args.out.mkdir(parents=True, exist_ok=True)
    name = f"{args.case}_{args.resolution}"
    vtu = args.out / f"{name}.vtu"
    m.to_meshio().write(vtu)
    (args.out / f"{name}_quality.json").write_text(json.dumps(m.quality, indent=2, default=float))
    print(report(m))
    print(f"wrote {vtu} and {name}_quality.json")
    return 0
