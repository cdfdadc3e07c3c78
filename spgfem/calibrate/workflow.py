"""The calibration workflow of a study: screen → ascent → rsm → optimise → verify.

* **screen** — Plackett–Burman (or 2^k) over all factors with centre points; main effects and
  contribution % per response (eq. R6 of :mod:`spgfem.calibrate.rsm`); the ``keep`` factors with the
  largest contribution (max over responses) stay active, the others are fixed at their centre.
* **ascent** — first-order fit of the ascent response on the active factors (the screening runs,
  or a 2-level design when there was no screen), path of steepest ascent/descent towards the
  target (eq. R7) from the centre, clipped to the factor ``limits``; the new box spans the best path
  point and its better neighbour (as the wheat paper did with its Table 6 levels 2 and 3).
* **rsm** — Box–Behnken (k ≥ 3) or face-centred central composite (k = 2; 3-level full factorial
  for k = 1) with centre points over the current box; one least-squares surface per response
  (quadratic by default, optional backward elimination).
* **optimise** — Derringer–Suich desirability of all responses (eq. R8) maximised in the box from
  several starts; all distinct optima are kept.
* **verify** — the best optima are simulated; if a response misses its target by more than its
  ``tolerance`` the box is shrunk around the optimum (``shrink`` × half-range, inside ``limits``)
  and rsm → optimise → verify repeat, up to ``rounds`` rounds (sequential response surfaces).
"""
from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path

import numpy as np

from spgfem.errors import UserError

from . import rsm
from .design import Factor, make_design, to_actual
from .run import LazyClient, ResultsTable, run_points


class _Evaluator:
    def __init__(self, study, table, client, serial, retry_failed, progress):
        self.study, self.table, self.client = study, table, client
        self.serial, self.retry_failed, self.progress = serial, retry_failed, progress
        self.n_new = 0

    def __call__(self, points, stage):
        before = len(self.table.load())
        recs = run_points(points, self.study.runner, self.study.response_names, self.table, stage=stage,
                          client=self.client, scheduler="serial" if self.serial else None,
                          replicates=self.study.replicates, retry_failed=self.retry_failed,
                          progress=self.progress)
        self.n_new += len(self.table.load()) - before
        return recs


def _fit_or_explain(fn, failed, n_total, stage):
    """Run a fit; if it fails while design points failed, say so (the failures are the cause)."""
    try:
        return fn()
    except UserError as exc:
        if failed:
            raise UserError(f"{stage}: {len(failed)} of {n_total} design points failed (first: "
                            f"{failed[0]['values']}: {failed[0]['error']}) and the rest cannot support the "
                            f"model: {exc}") from None
        raise


def _ok_rows(design_coded, recs, names):
    ok = [i for i, r in enumerate(recs) if r["status"] == "ok"]
    x = design_coded[ok]
    y = {n: np.array([recs[i]["responses"][n] for i in ok]) for n in names}
    failed = [{"values": recs[i]["values"], "error": recs[i]["error"]} for i in range(len(recs)) if i not in ok]
    return x, y, failed


def _goal(resp, observed):
    g = rsm.Goal(resp.name, kind=resp.goal, target=resp.target, low=resp.low, high=resp.high, weight=resp.weight)
    return rsm.default_limits(g, observed)


def _fit_dict(f: rsm.Fit, removed=None) -> dict:
    return {"response": f.response, "terms": f.term_names, "coef": f.coef.tolist(), "se": f.se.tolist(),
            "p": f.p.tolist(), "anova": [vars(r) for r in f.anova], "r2": f.r2, "r2_adj": f.r2_adj,
            "r2_pred": f.r2_pred, "adeq_precision": f.adeq_precision, "cv_percent": f.cv_percent,
            "equation": f.equation(), "removed": list(removed or []), "notes": list(f.notes)}


def _clip_box(lo, hi, factor: Factor, limits):
    a, b = limits.get(factor.name, (-math.inf, math.inf))
    w = hi - lo
    if lo < a:
        lo, hi = a, min(b, a + w)
    if hi > b:
        lo, hi = max(a, b - w), b
    return lo, hi


def run_study(study, *, scheduler: str | None = None, workers: int | None = None, out=None,
              progress: bool = True, retry_failed: bool = False, client=None, write_report: bool = True) -> dict:
    """Run the stages of ``study``; returns the summary (also written to ``out/summary.json``)."""
    out = Path(out) if out is not None else Path(study.out)
    out.mkdir(parents=True, exist_ok=True)
    table = ResultsTable(out / "points.jsonl")
    if hasattr(study.runner, "out_root"):  # runners that write a run directory per point
        study.runner.out_root = str((out / "cases").resolve())
    scheduler = scheduler if scheduler is not None else (study.dask.get("scheduler") or None)
    workers = workers if workers is not None else (study.dask.get("workers") or None)
    serial = scheduler == "serial"
    with contextlib.ExitStack() as stack:
        if client is not None or serial:
            cl = client
        else:  # opened on the first point that has to be simulated (a finished study needs none)
            cl = LazyClient(stack, scheduler, workers)
        ev = _Evaluator(study, table, cl, serial, retry_failed, progress)
        summary = _stages(study, ev)
    summary["new_points"] = ev.n_new
    summary["table"] = str(table.path)
    if write_report:
        from .report import write_report as _wr

        summary["report"] = str(_wr(study, summary, out))
    for rnd in summary.get("rounds", []):
        rnd.pop("_fits", None)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    return summary


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    return str(o)


def _stages(study, ev) -> dict:
    names = study.response_names
    seed = study.seed
    active = list(study.factors)
    fixed: dict[str, float] = {}
    summary: dict = {"study": study.name, "runner": study.runner_spec, "stages": list(study.stages),
                     "factors": [vars(f) for f in study.factors],
                     "responses": [{"name": r.name, "goal": r.goal, "target": r.target, "tolerance": r.tolerance,
                                    "unit": r.unit} for r in study.responses]}
    screen_x = screen_y = None

    def with_fixed(points):
        return [dict(p, **fixed) for p in points]

    # --- screen ---------------------------------------------------------------------------
    if "screen" in study.stages:
        s = study.screen
        d = make_design(s.get("design", "plackett_burman"), active, centre=int(s.get("centre", 3)),
                        runs=s.get("runs"), seed=seed, method=s.get("method", "pydoe3"))
        recs = ev(with_fixed(d.points()), "screen")
        x, y, failed = _ok_rows(d.coded[d.run_order], recs, names)
        effects = {}
        score = np.zeros(len(active))
        for n in names:
            eff = _fit_or_explain(lambda: rsm.main_effects(x, y[n], [f.name for f in active]), failed,
                                  len(recs), "screen")
            effects[n] = [vars(e) for e in eff]
            for e in eff:
                score[[f.name for f in active].index(e.factor)] = max(
                    score[[f.name for f in active].index(e.factor)], e.contribution)
        keep = int(s.get("keep", min(len(active), 3)))
        order = np.argsort(-score, kind="stable")[:keep]
        kept = [active[i] for i in sorted(order)]
        for f in active:
            if f not in kept:
                fixed[f.name] = f.centre
        screen_x, screen_y = x[:, sorted(order)], y
        summary["screen"] = {"design": d.kind, "runs": d.n_runs, "effects": effects, "kept": [f.name for f in kept],
                             "fixed": dict(fixed), "failed": failed,
                             "points": [_row(r) for r in recs]}
        active = kept
    # --- ascent ---------------------------------------------------------------------------
    if "ascent" in study.stages:
        a = study.ascent
        rname = a.get("response") or next((r.name for r in study.responses if r.goal == "target"), names[0])
        resp = next(r for r in study.responses if r.name == rname)
        if screen_x is None:
            kind = "two_level" if len(active) <= 5 else "plackett_burman"
            d0 = make_design(kind, active, centre=1, seed=seed)
            recs0 = ev(with_fixed(d0.points()), "ascent-fit")
            xs, ys, _ = _ok_rows(d0.coded[d0.run_order], recs0, names)
        else:
            xs, ys = screen_x, screen_y
        f1 = _fit_or_explain(lambda: rsm.fit(xs, ys[rname], "linear", None, rname), [], len(xs), "ascent")
        if resp.goal == "target":
            direction = 1 if f1.coef[0] < resp.target else -1
        else:
            direction = 1 if resp.goal == "maximize" else -1
        path = rsm.steepest_path(f1, int(a.get("steps", 5)), float(a.get("step", 1.0)), direction)
        act = to_actual(path, active)
        for j, f in enumerate(active):
            lo, hi = study.limits.get(f.name, (-math.inf, math.inf))
            act[:, j] = np.clip(act[:, j], lo, hi)
        pts = [dict(zip([f.name for f in active], map(float, row))) for row in act]
        recs = ev(with_fixed(pts), "ascent")
        yv = np.array([r["responses"].get(rname, math.nan) if r["status"] == "ok" else math.nan for r in recs])
        if resp.goal == "target":
            err = np.abs(yv - resp.target) / max(abs(resp.target), 1e-300)
        else:
            err = -direction * yv
        if not np.any(np.isfinite(err)):
            raise UserError("ascent: every point on the path failed; see the points table")
        err = np.where(np.isfinite(err), err, np.inf)
        i, j, lows, highs = rsm.ascent_box(act, err)
        new = []
        for c, f in enumerate(active):
            lo, hi = lows[c], highs[c]
            if hi - lo <= 1e-9 * (f.high - f.low):
                lo, hi = f.low, f.high
            new.append(Factor(f.name, float(lo), float(hi), f.unit, f.label))
        summary["ascent"] = {"response": rname, "direction": direction, "fit": _fit_dict(f1),
                             "path": [{"step": t, "values": pts[t], "response": float(yv[t]),
                                       "error": float(err[t]) if resp.goal == "target" else None,
                                       "status": recs[t]["status"]} for t in range(len(pts))],
                             "best_step": i, "neighbour_step": j,
                             "box": {f.name: [f.low, f.high] for f in new}}
        active = new
    # --- rsm / optimise / verify rounds -----------------------------------------------------
    if "rsm" in study.stages:
        rounds = int(study.verify.get("rounds", 3)) if "verify" in study.stages else 1
        summary["rounds"] = []
        for rnd in range(1, rounds + 1):
            info = _rsm_round(study, ev, active, fixed, rnd, with_fixed, seed)
            summary["rounds"].append(info)
            if "verify" not in study.stages or info["verified"]:
                break
            best = info["optima"][0]["values"] if info["optima"] else None
            if best is None:
                break
            shrink = float(study.verify.get("shrink", 0.5))
            new = []
            for f in active:
                half = f.half_range * shrink
                lo, hi = _clip_box(best[f.name] - half, best[f.name] + half, f, study.limits)
                new.append(Factor(f.name, float(lo), float(hi), f.unit, f.label))
            active = new
        last = summary["rounds"][-1]
        summary["result"] = {"verified": last.get("verified"), "round": last["round"],
                             "values": last["optima"][0]["values"] if last["optima"] else None,
                             "simulated": last.get("verification", [{}])[0].get("responses") if last.get("verification") else None,
                             "predicted": last["optima"][0]["predicted"] if last["optima"] else None}
    return summary


def _row(rec):
    return {"values": rec["values"], "status": rec["status"], "responses": rec["responses"], "error": rec["error"],
            "id": rec["id"]}


def _rsm_round(study, ev, active, fixed, rnd, with_fixed, seed) -> dict:
    r = study.rsm
    names = study.response_names
    k = len(active)
    kind = r.get("design", "auto")
    if kind == "auto":
        kind = "box_behnken" if k >= 3 else ("central_composite" if k == 2 else "full_factorial")
    d = make_design(kind, active, centre=int(r.get("centre", 3)), seed=seed,
                    alpha=r.get("alpha", "face"), levels=[3] * k if kind == "full_factorial" else None)
    recs = ev(with_fixed(d.points()), f"rsm{rnd}")
    x, y, failed = _ok_rows(d.coded[d.run_order], recs, names)
    terms = r.get("terms", "quadratic")
    labels = rsm.default_labels(k)
    fits, fit_info = {}, {}
    for n in names:
        if r.get("eliminate", False):
            f, removed = _fit_or_explain(lambda: rsm.backward_eliminate(
                x, y[n], terms, labels, n, float(r.get("alpha_out", 0.05)), bool(r.get("hierarchy", True))),
                failed, len(recs), f"rsm round {rnd}")
        else:
            f, removed = _fit_or_explain(lambda: rsm.fit(x, y[n], terms, labels, n), failed, len(recs),
                                         f"rsm round {rnd}"), []
        fits[n] = f
        fit_info[n] = _fit_dict(f, removed)
    info = {"round": rnd, "design": kind, "box": {f.name: [f.low, f.high] for f in active}, "labels": labels,
            "factors": [vars(f) for f in active], "fits": fit_info, "failed": failed,
            "points": [_row(rc) for rc in recs], "optima": [], "verified": None, "_fits": fits}
    if "optimise" not in study.stages:
        return info
    o = study.optimise
    goals = [_goal(resp, y[resp.name]) for resp in study.responses]
    opt = rsm.optimise(fits, goals, k, restarts=int(o.get("restarts", 20)), seed=seed + rnd,
                       distinct_tol=float(o.get("distinct_tol", 0.05)))
    for q in opt:
        vals = dict(zip([f.name for f in active], map(float, to_actual(q.coded[None, :], active)[0])))
        info["optima"].append({"coded": q.coded.tolist(), "values": dict(vals, **fixed),
                               "desirability": q.desirability, "predicted": q.predicted})
    info["goals"] = [vars(g) for g in goals]
    if "verify" not in study.stages or not opt:
        return info
    npts = int(study.verify.get("points", 1))
    vp = [q["values"] for q in info["optima"][:npts]]
    vrecs = ev(vp, f"verify{rnd}")
    ver = []
    all_ok = True
    for q, rec in zip(info["optima"][:npts], vrecs):
        errs = {}
        ok = rec["status"] == "ok"
        for resp in study.responses:
            if rec["status"] != "ok":
                break
            sim = rec["responses"][resp.name]
            if resp.goal == "target":
                e = abs(sim - resp.target) / abs(resp.target) if resp.target != 0 else abs(sim)
                errs[resp.name] = e
                ok = ok and e <= resp.tolerance
        ver.append({"values": q["values"], "status": rec["status"], "error": rec["error"],
                    "responses": rec["responses"], "predicted": q["predicted"], "relative_error": errs, "passed": ok})
        all_ok = all_ok and ok
    # verified when the best optimum passes
    info["verification"] = ver
    info["verified"] = bool(ver and ver[0]["passed"])
    return info
