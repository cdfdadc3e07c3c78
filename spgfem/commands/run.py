"""``spgfem run CASE.toml``: run a generic case file (SPG/FEM parts, boundaries) to its end time."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("run", help="run a case file",
                       description="Validate and run a TOML case file; writes VTU/PVD, history.csv "
                                   "and summary.json into the output directory.")
    p.add_argument("case", type=Path, help="case file (TOML)")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: [output].dir)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from spgfem import case as casemod
    from spgfem.run_case import run

    c = casemod.load(args.case)
    summary = run(c, out_dir=args.out, progress=not args.no_progress)
    e = summary.get("energies", {})
    print(f"{summary['status']}: {summary.get('steps')} steps, t = {summary.get('time'):.4g} s, "
          f"wall {summary['wall_time_s']:.1f} s, energy balance error {e.get('balance_error', float('nan')):.2e}")
    return 0
