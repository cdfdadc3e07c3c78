"""Verification harness: discovers the case modules of this package, runs them, writes the report.

A case module is named after its ID in the verification list (``A5_cantilever``, ``B2_triaxial``,
...) and defines::

    TITLE = "one line: what it checks"
    QUICK = True            # cheap enough for `spgfem verify --quick` and `make test`
    def run(ctx: Context) -> list[CaseResult]   # one row per checked quantity

Rows are built with :func:`compare` (measured vs reference with a tolerance) or :func:`not_run`.
A case that raises, or cannot run yet, is reported as ``not run`` — never as passed.
"""
from __future__ import annotations

import importlib
import json
import pkgutil
import re
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

CASE_MODULE = re.compile(r"^[A-Z][A-Z0-9]*_\w+$")
DEFAULT_OUT = Path("results") / "verification"


@dataclass
class CaseResult:
    """One row of the report. ``error`` is relative when ``relative`` else absolute."""

    case: str
    quantity: str
    measured: float | None
    reference: float | None
    tolerance: float | None
    passed: bool
    status: str  # "passed" | "failed" | "not run"
    unit: str = ""
    error: float | None = None
    relative: bool = True
    source: str = ""
    note: str = ""
    plots: list[str] = field(default_factory=list)


@dataclass
class Context:
    """What a case gets: where to write plots, and whether to run the quick variant."""

    out_dir: Path
    quick: bool = False

    def plot_path(self, name: str) -> Path:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        return self.out_dir / name


def compare(case: str, quantity: str, measured: float, reference: float, tolerance: float, *,
            relative: bool = True, unit: str = "", source: str = "", note: str = "",
            plots: list[str] | None = None, mode: str = "abs_le") -> CaseResult:
    """Row for ``measured`` vs ``reference``.

    ``relative``: error = |m − r| / |r| (else |m − r|). ``mode``: ``"abs_le"`` passes when
    error ≤ tolerance; ``"ge"`` passes when measured ≥ reference (tolerance unused, e.g. "≥ 3×");
    ``"le"`` passes when measured ≤ reference.
    """
    import math

    m = float(measured)
    r = float(reference)
    if mode == "abs_le":
        err = abs(m - r) / abs(r) if relative and r != 0 else abs(m - r)
        passed = math.isfinite(err) and err <= tolerance
    elif mode == "ge":
        err = m - r
        passed = math.isfinite(m) and m >= r
    elif mode == "le":
        err = m - r
        passed = math.isfinite(m) and m <= r
    else:
        raise ValueError(f"compare: unknown mode {mode!r}")
    return CaseResult(case=case, quantity=quantity, measured=m, reference=r, tolerance=tolerance,
                      passed=bool(passed), status="passed" if passed else "failed", unit=unit,
                      error=float(err), relative=relative, source=source,
                      note=(note + (f" [{mode}]" if mode != "abs_le" else "")).strip(),
                      plots=list(plots or []))


def not_run(case: str, reason: str, quantity: str = "-") -> CaseResult:
    return CaseResult(case=case, quantity=quantity, measured=None, reference=None, tolerance=None,
                      passed=False, status="not run", note=reason)


def discover() -> dict[str, object]:
    """Case modules of the ``verification`` package, by name, sorted."""
    import verification

    found = {}
    for info in pkgutil.iter_modules(verification.__path__):
        if CASE_MODULE.match(info.name):
            found[info.name] = info.name
    return dict(sorted(found.items()))


def case_names(quick: bool | None = None) -> list[str]:
    names = list(discover())
    if quick is None:
        return names
    out = []
    for n in names:
        try:
            mod = importlib.import_module(f"verification.{n}")
        except Exception:  # import errors are reported by run_case
            out.append(n)
            continue
        if getattr(mod, "QUICK", False) or not quick:
            out.append(n)
    return out


def run_case(name: str, out_dir: Path | str = DEFAULT_OUT, quick: bool = False) -> list[CaseResult]:
    """Run one case module; exceptions become a ``not run`` row carrying the error."""
    ctx = Context(out_dir=Path(out_dir), quick=quick)
    try:
        mod = importlib.import_module(f"verification.{name}")
        rows = mod.run(ctx)
        if isinstance(rows, CaseResult):
            rows = [rows]
        rows = list(rows)
        if not rows:
            rows = [not_run(name, "case returned no result")]
    except Exception as exc:  # a crash is never a pass
        tb = traceback.format_exc(limit=3).strip().splitlines()[-1]
        rows = [not_run(name, f"{type(exc).__name__}: {exc} ({tb})")]
    return rows


def run_all(names: list[str] | None = None, out_dir: Path | str = DEFAULT_OUT, quick: bool = False,
            progress: bool = True) -> list[CaseResult]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = names if names is not None else case_names(quick=quick)
    known = discover()
    rows: list[CaseResult] = []
    timings = {}
    for n in names:
        if n not in known:
            import difflib

            close = difflib.get_close_matches(n, list(known), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise KeyError(f"unknown verification case {n!r}{hint}")
        t0 = time.perf_counter()
        if progress:
            print(f"[verify] {n} ...", flush=True)
        case_rows = run_case(n, out_dir, quick)
        timings[n] = time.perf_counter() - t0
        rows.extend(case_rows)
        if progress:
            st = {r.status for r in case_rows}
            print(f"[verify] {n}: {', '.join(sorted(st))} ({timings[n]:.1f} s)", flush=True)
    write_report(rows, out_dir, quick=quick, timings=timings)
    return rows


def _fmt(x: float | None) -> str:
    if x is None:
        return "—"
    ax = abs(x)
    if ax != 0 and (ax < 1e-3 or ax >= 1e5):
        return f"{x:.4e}"
    return f"{x:.6g}"


def write_report(rows: list[CaseResult], out_dir: Path, quick: bool = False,
                 timings: dict[str, float] | None = None) -> tuple[Path, Path]:
    """Write ``results.json`` and ``report.md`` (table + plots) into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    js = out_dir / "results.json"
    js.write_text(json.dumps([asdict(r) for r in rows], indent=2, default=float))
    n_pass = sum(r.status == "passed" for r in rows)
    n_fail = sum(r.status == "failed" for r in rows)
    n_nr = sum(r.status == "not run" for r in rows)
    lines = [
        "# spgfem verification report",
        "",
        f"Mode: {'quick' if quick else 'full'}. Rows: {len(rows)} — {n_pass} passed, {n_fail} failed, {n_nr} not run.",
        "",
        "| case | quantity | measured | reference | error | tolerance | status | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        bound = "[ge]" in r.note or "[le]" in r.note
        err = "—" if r.error is None else (f"{100 * r.error:.3g} %" if r.relative and not bound else _fmt(r.error))
        if r.tolerance is None:
            tol = "—"
        elif bound:
            tol = "≥ reference" if "[ge]" in r.note else "≤ reference"
        else:
            tol = f"{100 * r.tolerance:.3g} %" if r.relative else _fmt(r.tolerance)
        unit = f" {r.unit}" if r.unit else ""
        note = r.note.replace("|", "/").replace("\n", " ")
        lines.append(f"| {r.case} | {r.quantity} | {_fmt(r.measured)}{unit} | {_fmt(r.reference)}{unit} | "
                     f"{err} | {tol} | {r.status} | {note} |")
    if timings:
        lines += ["", "## Wall time per case", "", "| case | seconds |", "|---|---|"]
        lines += [f"| {k} | {v:.1f} |" for k, v in timings.items()]
    sources = {}
    for r in rows:
        if r.source:
            sources.setdefault(r.case, r.source)
    if sources:
        lines += ["", "## Reference sources", ""]
        lines += [f"- **{k}**: {v}" for k, v in sources.items()]
    plots = []
    for r in rows:
        for p in r.plots:
            if p not in plots:
                plots.append(p)
    if plots:
        lines += ["", "## Plots", ""]
        for p in plots:
            rel = Path(p).name if Path(p).parent == out_dir else p
            lines += [f"![{Path(p).stem}]({rel})", ""]
    md = out_dir / "report.md"
    md.write_text("\n".join(lines) + "\n")
    return md, js
