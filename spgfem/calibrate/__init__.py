"""Calibration workflow: designs, response surfaces, optimisation, parallel execution on Dask.

* :mod:`.design`   — factorial, fractional, Plackett–Burman, Box–Behnken, central composite, Latin
  hypercube; coded ↔ actual levels (eq. D1), centre points, seeded run order.
* :mod:`.rsm`      — least squares with ANOVA, R², adjusted/predicted R², adequate precision, lack
  of fit (eqs. R1–R5); screening effects (R6); steepest ascent (R7); desirability (R8).
* :mod:`.table`    — design tables from CSV (incomplete rows refused unless dropped explicitly).
* :mod:`.runners`  — what a design point runs: ``material_point``, ``python:module:function``.
* :mod:`.run`      — Dask execution, resumable JSON-lines results table.
* :mod:`.study`    — study files (TOML); :mod:`.workflow` — the stages; :mod:`.report` — report.md.
* :mod:`.analytic` — closed-form Mohr–Coulomb strengths (a runner with a known inverse).

Command line: ``spgfem calibrate STUDY.toml [--scheduler ADDRESS] [--workers N]``.
"""
