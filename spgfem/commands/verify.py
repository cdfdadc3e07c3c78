"""``spgfem verify``: run the verification cases and write the report."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("verify", help="run verification cases, write report.md, plots and results.json",
                       description="Run the verification cases (verification/*) and write report.md, "
                                   "PNG plots and results.json into --out.")
    p.add_argument("--case", action="append", metavar="NAME",
                   help="run only this case (repeatable); default: all (or all quick ones)")
    p.add_argument("--quick", action="store_true", help="only the fast cases, in their quick variant")
    p.add_argument("--out", type=Path, default=Path("results") / "verification",
                   help="output directory (default results/verification)")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from spgfem.errors import UserError
    from verification import harness

    if args.list:
        import importlib

        for n in harness.case_names():
            try:
                mod = importlib.import_module(f"verification.{n}")
                print(f"{n:32s} {'quick' if getattr(mod, 'QUICK', False) else 'full '}  {getattr(mod, 'TITLE', '')}")
            except Exception as exc:
                print(f"{n:32s} import error: {exc}")
        return 0
    try:
        rows = harness.run_all(args.case, out_dir=args.out, quick=args.quick)
    except KeyError as exc:
        raise UserError(str(exc).strip("'\"")) from None
    failed = [r for r in rows if r.status == "failed"]
    nr = [r for r in rows if r.status == "not run"]
    print(f"{len(rows)} rows: {len(rows) - len(failed) - len(nr)} passed, {len(failed)} failed, "
          f"{len(nr)} not run -> {args.out / 'report.md'}")
    for r in failed + nr:
        print(f"  {r.status}: {r.case} {r.quantity} {r.note}")
    return 1 if failed or nr else 0
