"""``spgfem bench NAME [--json]``: run a benchmark of ``benchmarks/`` and print one JSON object per result.

Benchmarks live in the source tree's ``benchmarks/bench_<name>.py`` (not an installed package:
they are found next to the ``spgfem`` package of an editable install or in the current directory).
Each defines ``main(argv) -> list[dict]``. Benchmarks measure speed; they are never part of the tests.
"""
from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path


def benchmark_dirs() -> list[Path]:
    here = Path(__file__).resolve().parents[2] / "benchmarks"
    cwd = Path.cwd() / "benchmarks"
    return [d for d in dict.fromkeys([here, cwd]) if d.is_dir()]


def available() -> dict[str, Path]:
    found = {}
    for d in benchmark_dirs():
        for f in sorted(d.glob("bench_*.py")):
            found.setdefault(f.stem[len("bench_"):], f)
    return found


def register(sub) -> None:
    names = ", ".join(available()) or "none found"
    p = sub.add_parser("bench", help="run a benchmark (JSON output)",
                       description=f"Run a benchmark from benchmarks/ and print its results. Available: {names}. "
                                   "Options after NAME are passed to the benchmark (try: spgfem bench NAME -- --help).")
    p.add_argument("name", nargs="?", help="benchmark name")
    p.add_argument("--json", action="store_true", help="one JSON object per line (default: indented)")
    p.add_argument("--list", action="store_true", help="list benchmarks")
    p.add_argument("args", nargs=argparse.REMAINDER, help="extra options for the benchmark")
    p.set_defaults(func=_run)


def _run(args) -> int:
    import json

    from spgfem.errors import UserError

    found = available()
    extra = list(args.args)
    if "--json" in extra:
        extra.remove("--json")
        args.json = True
    if args.list or not args.name:
        for n, f in found.items():
            print(f"{n:16s} {f}")
        return 0 if args.list else 2
    if args.name not in found:
        import difflib

        close = difflib.get_close_matches(args.name, list(found), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UserError(f"unknown benchmark {args.name!r}{hint}; available: {', '.join(found) or 'none'}")
    spec = importlib.util.spec_from_file_location(f"spgfem_bench_{args.name}", found[args.name])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    results = mod.main(extra)
    for r in results:
        print(json.dumps(r) if args.json else json.dumps(r, indent=2))
    return 0
