"""Markdown report of a calibration study (tables + PNG plots) from the workflow summary."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import plots
from .design import Factor


def _g(x) -> str:
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf"
    ax = abs(x)
    if ax != 0 and (ax < 1e-3 or ax >= 1e5):
        return f"{x:.4e}"
    return f"{x:.5g}"


def _table(header, rows) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(str(c).replace("|", "/") for c in r) + " |")
    return out + [""]


def write_report(study, summary: dict, out: Path) -> Path:
    out = Path(out)
    L = [f"# Calibration study `{study.name}`", ""]
    if study.description:
        L += [study.description, ""]
    L += [f"Runner: `{study.runner_spec}`. Stages: {', '.join(study.stages)}. Seed {study.seed}. "
          f"Points table: `{Path(summary['table']).name}` ({summary['new_points']} new simulations in this run).", ""]
    L += ["## Factors", ""] + _table(["factor", "low", "high", "unit", "limits"],
                                     [[f.name, _g(f.low), _g(f.high), f.unit, study.limits.get(f.name, "—")]
                                      for f in study.factors])
    L += ["## Responses", ""] + _table(["response", "goal", "target", "tolerance", "unit"],
                                       [[r.name, r.goal, _g(r.target), _g(r.tolerance), r.unit]
                                        for r in study.responses])
    if "screen" in summary:
        s = summary["screen"]
        L += ["## Screening", "", f"Design {s['design']}, {s['runs']} runs. Kept: {', '.join(s['kept'])}; "
              f"fixed at the centre: {s['fixed'] or '—'}.", ""]
        from .rsm import Effect

        for n, effs in s["effects"].items():
            L += [f"### {n}", ""] + _table(["rank", "factor", "effect", "SS", "contribution %", "p"],
                                           [[e["rank"], e["factor"], _g(e["effect"]), _g(e["ss"]),
                                             _g(e["contribution"]), _g(e["p"])] for e in effs])
            png = plots.pareto([Effect(**e) for e in effs], out / f"screen_pareto_{n}.png",
                               title=f"Pareto of effects: {n}")
            L += [f"![pareto {n}]({png.name})", ""]
        L += _failed(s["failed"])
    if "ascent" in summary:
        a = summary["ascent"]
        names = list(a["path"][0]["values"])
        L += ["## Steepest ascent", "", f"Response {a['response']}, direction {a['direction']:+d}; "
              f"first-order fit: {a['fit']['equation']}. Best step {a['best_step']}, neighbour "
              f"{a['neighbour_step']}; new box: {a['box']}.", ""]
        L += _table(["step"] + names + [a["response"], "rel. error", "status"],
                    [[p["step"]] + [_g(p["values"][n]) for n in names] + [_g(p["response"]), _g(p["error"]), p["status"]]
                     for p in a["path"]])
        tgt = next((r.target for r in study.responses if r.name == a["response"]), None)
        png = plots.ascent([p["step"] for p in a["path"]], [p["response"] for p in a["path"]],
                           out / "ascent_path.png", target=tgt, label=a["response"])
        L += [f"![ascent]({png.name})", ""]
    for rnd in summary.get("rounds", []):
        L += _round(study, rnd, out)
    res = summary.get("result")
    if res:
        L += ["## Result", ""]
        if res["values"] is None:
            L += ["No optimum with desirability > 0 was found in the box.", ""]
        else:
            L += _table(["parameter", "value"], [[k, _g(v)] for k, v in res["values"].items()])
            if res.get("simulated"):
                rows = []
                for r in study.responses:
                    sim = res["simulated"].get(r.name)
                    pred = (res["predicted"] or {}).get(r.name)
                    err = abs(sim - r.target) / abs(r.target) if (sim is not None and r.target) else None
                    rows.append([r.name, _g(r.target), _g(pred), _g(sim), _g(None if err is None else 100 * err),
                                 _g(100 * r.tolerance)])
                L += _table(["response", "target", "predicted", "simulated", "error %", "tolerance %"], rows)
            L += [f"Verified: **{res['verified']}** (round {res['round']}).", ""]
    md = out / "report.md"
    md.write_text("\n".join(L) + "\n")
    return md


def _failed(failed) -> list[str]:
    if not failed:
        return []
    return ["Failed points (kept out of the analysis):", ""] + _table(
        ["values", "error"], [[f["values"], f["error"]] for f in failed])


def _round(study, rnd, out) -> list[str]:
    labs = ", ".join(f"{lab} = {f['name']}" for lab, f in zip(rnd["labels"], rnd["factors"]))
    L = [f"## Response surface, round {rnd['round']}", "",
         f"Design {rnd['design']} over the box {rnd['box']} (coded labels {labs}).", ""]
    facs = [Factor(f["name"], f["low"], f["high"], f["unit"], f["label"]) for f in rnd["factors"]]
    fits = rnd.get("_fits", {})
    ver = rnd.get("verification") or []
    for n, fi in rnd["fits"].items():
        L += [f"### {n}", "", f"`{fi['equation']}` (coded units)"
              + (f"; removed by backward elimination: {', '.join(fi['removed'])}" if fi["removed"] else ""), ""]
        L += _table(["source", "SS", "df", "MS", "F", "p"],
                    [[a["source"], _g(a["ss"]), a["df"], _g(a["ms"]), _g(a["f"]), _g(a["p"])] for a in fi["anova"]])
        L += [f"R² = {_g(fi['r2'])}, adjusted R² = {_g(fi['r2_adj'])}, predicted R² = {_g(fi['r2_pred'])}, "
              f"adequate precision = {_g(fi['adeq_precision'])}, CV = {_g(fi['cv_percent'])} %.", ""]
        L += [f"Note: {t}" for t in fi["notes"]] + ([""] if fi["notes"] else [])
        f = fits.get(n)
        if f is not None:
            extra = ([v["responses"][n] for v in ver if v["status"] == "ok"],
                     [v["predicted"][n] for v in ver if v["status"] == "ok"])
            png = plots.predicted_vs_actual(f.y, f.fitted, out / f"round{rnd['round']}_{n}_pred_vs_sim.png",
                                            label=n, extra=extra)
            L += [f"![predicted vs simulated {n}]({png.name})", ""]
            if len(facs) >= 2:
                opt = np.array(rnd["optima"][0]["coded"]) if rnd["optima"] else None
                tgt = next((r.target for r in study.responses if r.name == n), None)
                png = plots.contour(f, 0, 1, facs, out / f"round{rnd['round']}_{n}_surface.png",
                                    fixed_coded=opt, target=tgt, optimum=opt)
                L += [f"![surface {n}]({png.name})", ""]
    L += _failed(rnd["failed"])
    if rnd["optima"]:
        names = list(rnd["optima"][0]["values"])
        L += [f"Distinct optima ({len(rnd['optima'])}):", ""]
        L += _table(names + ["desirability"] + [f"pred. {n}" for n in rnd["fits"]],
                    [[_g(o["values"][k]) for k in names] + [_g(o["desirability"])] +
                     [_g(o["predicted"][n]) for n in rnd["fits"]] for o in rnd["optima"][:10]])
    if ver:
        L += ["Verification (simulated at the optimum):", ""]
        L += _table(["response", "predicted", "simulated", "rel. error", "passed"],
                    [[n, _g(v["predicted"].get(n)), _g(v["responses"].get(n)), _g(v["relative_error"].get(n)),
                      v["passed"]] for v in ver for n in rnd["fits"]])
    return L
