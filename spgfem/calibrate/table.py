"""Loading measured or published design tables (CSV with ``#`` comment lines).

A table row with an empty cell in a requested column is *incomplete*: :func:`load_design_table`
refuses it with an error naming the row and the columns, unless the caller drops incomplete rows
explicitly (``drop_incomplete=True``), in which case the dropped rows are returned so that a
report can say what was left out.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spgfem.errors import UserError


@dataclass
class DesignTable:
    columns: list[str]
    x: np.ndarray  # (n, k) the factor columns
    y: dict[str, np.ndarray]  # response columns
    run: list[str]  # run labels (the 'run' column, or row numbers)
    dropped: list[str]  # run labels of incomplete rows dropped on request
    comments: list[str]


def load_design_table(path, factors: list[str], responses: list[str], *, drop_incomplete: bool = False,
                      run_column: str = "run") -> DesignTable:
    """Read ``factors`` and ``responses`` columns of the CSV at ``path`` as floats."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"design table {path} not found")
    comments, lines = [], []
    for line in path.read_text().splitlines():
        (comments if line.lstrip().startswith("#") else lines).append(line)
    rows = list(csv.DictReader([ln for ln in lines if ln.strip()]))
    if not rows:
        raise UserError(f"{path}: no data rows")
    header = list(rows[0].keys())
    for c in list(factors) + list(responses):
        if c not in header:
            import difflib

            close = difflib.get_close_matches(c, header, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise UserError(f"{path}: no column {c!r}{hint}; columns: {header}")
    xs, ys, runs, dropped = [], {r: [] for r in responses}, [], []
    for i, row in enumerate(rows):
        label = row.get(run_column) or str(i + 1)
        missing = [c for c in list(factors) + list(responses) if (row.get(c) or "").strip() == ""]
        if missing:
            if drop_incomplete:
                dropped.append(label)
                continue
            raise UserError(f"{path}: run {label} is incomplete (no value in {', '.join(missing)}); "
                            "drop it explicitly (drop_incomplete=True / drop_incomplete = true) or complete it")
        try:
            xv = [float(row[c]) for c in factors]
            yv = {c: float(row[c]) for c in responses}
        except ValueError as exc:
            raise UserError(f"{path}: run {label}: {exc}") from None
        if not all(math.isfinite(v) for v in xv + list(yv.values())):
            raise UserError(f"{path}: run {label} has a non-finite value")
        xs.append(xv)
        for c in responses:
            ys[c].append(yv[c])
        runs.append(label)
    return DesignTable(columns=header, x=np.array(xs, dtype=float),
                       y={c: np.array(v, dtype=float) for c, v in ys.items()}, run=runs, dropped=dropped,
                       comments=comments)
