"""``spgfem calibrate STUDY.toml``: run a calibration study (screen → ascent → rsm → optimise → verify)
on Dask and write report.md, PNG plots, summary.json and the resumable points table."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "calibrate", help="run a calibration study (DOE + response surface + optimisation) on Dask",
        description="Run the stages of a calibration study file (factors with ranges, responses with "
                    "targets, runner, designs) with the design points as Dask tasks, and write report.md, "
                    "PNG plots, summary.json and points.jsonl into the output directory. Rerunning the same "
                    "study resumes: points already in points.jsonl are not simulated again.")
    p.add_argument("study", type=Path, help="study file (TOML)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="address of an existing Dask scheduler (tcp://host:port); default: a LocalCluster; "
                        "'serial' runs the points in this process")
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: [dask] workers of the study, else the CPU count)")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: study.out)")
    p.add_argument("--retry-failed", action="store_true", help="rerun points recorded as failed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from spgfem.calibrate.study import load_study
    from spgfem.calibrate.workflow import run_study
    from spgfem.errors import UserError

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers = {args.workers} must be >= 1")
    study = load_study(args.study)
    summary = run_study(study, scheduler=args.scheduler, workers=args.workers, out=args.out,
                        progress=not args.no_progress, retry_failed=args.retry_failed)
    res = summary.get("result") or {}
    print(f"calibrate {study.name}: {summary['new_points']} new points; report {summary.get('report')}")
    if res.get("values"):
        vals = ", ".join(f"{k} = {v:.6g}" for k, v in res["values"].items())
        print(f"  optimum: {vals}; verified: {res.get('verified')}")
    return 0 if res.get("verified") in (True, None) else 1
