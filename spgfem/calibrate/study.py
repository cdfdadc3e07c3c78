"""Study files (TOML): factors with ranges, responses with targets, designs, runner, stages.

::

    [study]
    name = "mc_c_phi"
    runner = "material_point"          # | "shear" | "python:module:function" | "case:PATH" (relative to the study file)
    stages = ["screen", "ascent", "rsm", "optimise", "verify"]   # any ordered subset
    seed = 1                           # design run order, optimiser starts
    replicates = "reuse"               # identical points simulated once ("rerun": each replicate)
    out = "results/calibrate/mc_c_phi" # default results/calibrate/<name> (relative to the cwd)

    [runner.card]                      # material_point: the base card, LS-DYNA field names, SI
                                       # (runner "shear": [runner.shear] with ShearConfig fields)
    model = "mohr_coulomb"
    RO = 1800.0
    GMOD = 5.0e6

    [factors."card.CVAL"]              # dotted name mapped onto the runner's parameters
    low = 5.0e3                        # Pa; low < high
    high = 2.0e4
    unit = "Pa"
    limits = [0.0, 1.0e7]              # optional hard bounds for the ascent path and zooming

    [responses.ucs]
    target = 34641.0                   # goal "target" (or goal = "maximize"/"minimize")
    tolerance = 0.02                   # verify: |simulated − target| ≤ tolerance·|target|
    test = "unconfined"                # material_point: driver path, its args, result attribute
    args = { axial_strain = 0.02, n_steps = 200 }
    quantity = "peak_q"

    [screen]   design = "plackett_burman", runs, centre = 3, keep = 3, method = "pydoe3"
    [ascent]   response, steps = 5, step = 1.0
    [rsm]      design = "auto" (BBD for k ≥ 3, face CCD for k = 2), centre = 3, alpha = "face",
               terms = "quadratic", eliminate = false, alpha_out = 0.05, hierarchy = true
    [optimise] restarts = 20, distinct_tol = 0.05
    [verify]   rounds = 3, shrink = 0.5, points = 1
    [dask]     scheduler = "" (LocalCluster), workers = 0 (= CPU count)

Every table and key is checked: an unknown one is an error naming it and the closest valid key.
"""
from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from spgfem.errors import UserError

from .design import Factor
from .runners import make_runner

STAGES = ("screen", "ascent", "rsm", "optimise", "verify")
TABLES = {
    "study": {"name", "runner", "stages", "seed", "replicates", "out", "description"},
    "runner": {"card", "shear"},
    "factors": None,
    "responses": None,
    "screen": {"design", "runs", "centre", "keep", "method"},
    "ascent": {"response", "steps", "step"},
    "rsm": {"design", "centre", "alpha", "terms", "eliminate", "alpha_out", "hierarchy"},
    "optimise": {"restarts", "distinct_tol"},
    "verify": {"rounds", "shrink", "points"},
    "dask": {"scheduler", "workers"},
}
FACTOR_KEYS = {"low", "high", "unit", "limits", "label"}
RESPONSE_KEYS = {"target", "goal", "tolerance", "weight", "low", "high", "unit", "test", "args", "quantity"}


def _check_keys(table: dict, allowed, where: str):
    for k in table:
        if k not in allowed:
            c = difflib.get_close_matches(k, list(allowed), n=1)
            hint = f" (did you mean {c[0]!r}?)" if c else ""
            raise UserError(f"{where}: unknown key {k!r}{hint}; allowed: {', '.join(sorted(allowed))}")


def _num(v, where, lo=-math.inf, hi=math.inf, integer=False, lo_inc=True):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserError(f"{where} = {v!r} must be a number")
    if integer and int(v) != v:
        raise UserError(f"{where} = {v!r} must be an integer")
    ok = (v >= lo if lo_inc else v > lo) and v <= hi and math.isfinite(v)
    if not ok:
        lb = "[" if lo_inc else "("
        raise UserError(f"{where} = {v:g} is outside the allowed range {lb}{lo:g}, {hi:g}]")
    return int(v) if integer else float(v)


@dataclass
class Response:
    name: str
    goal: str = "target"
    target: float | None = None
    tolerance: float = 0.02
    weight: float = 1.0
    low: float | None = None
    high: float | None = None
    unit: str = ""
    runner: dict = field(default_factory=dict)  # runner-specific keys (test, args, quantity)


@dataclass
class Study:
    name: str
    runner_spec: str
    runner: object
    factors: list[Factor]
    limits: dict[str, tuple[float, float]]
    responses: list[Response]
    stages: list[str]
    seed: int = 0
    replicates: str = "reuse"
    out: Path = Path("results/calibrate")
    screen: dict = field(default_factory=dict)
    ascent: dict = field(default_factory=dict)
    rsm: dict = field(default_factory=dict)
    optimise: dict = field(default_factory=dict)
    verify: dict = field(default_factory=dict)
    dask: dict = field(default_factory=dict)
    source: Path | None = None
    description: str = ""

    @property
    def response_names(self) -> list[str]:
        return [r.name for r in self.responses]


def load_study(path) -> Study:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"study file {path} not found")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML ({exc})") from None
    return parse_study(data, source=path)


def parse_study(data: dict, source: Path | None = None) -> Study:
    _check_keys(data, TABLES, "study file")
    for t, keys in TABLES.items():
        if t in data and keys is not None:
            if not isinstance(data[t], dict):
                raise UserError(f"[{t}] must be a table")
            _check_keys(data[t], keys, f"[{t}]")
    st = data.get("study", {})
    name = st.get("name")
    if not isinstance(name, str) or not name:
        raise UserError("[study] name is required (a non-empty string)")
    runner_spec = st.get("runner")
    stages = st.get("stages", ["rsm", "optimise", "verify"])
    if not isinstance(stages, list) or not stages:
        raise UserError(f"study.stages = {stages!r} must be a non-empty list of {', '.join(STAGES)}")
    for s in stages:
        if s not in STAGES:
            c = difflib.get_close_matches(str(s), STAGES, n=1)
            raise UserError(f"study.stages: unknown stage {s!r}" + (f" (did you mean {c[0]!r}?)" if c else "")
                            + f"; allowed: {', '.join(STAGES)}")
    if [s for s in STAGES if s in stages] != list(stages):
        raise UserError(f"study.stages = {stages}: stages run in the order {', '.join(STAGES)}")
    if "verify" in stages and "optimise" not in stages:
        raise UserError("study.stages: 'verify' needs 'optimise'")
    if "optimise" in stages and "rsm" not in stages:
        raise UserError("study.stages: 'optimise' needs 'rsm'")
    seed = _num(st.get("seed", 0), "study.seed", 0, 2 ** 32 - 1, integer=True)
    replicates = st.get("replicates", "reuse")
    if replicates not in ("reuse", "rerun"):
        raise UserError(f"study.replicates = {replicates!r}; allowed: 'reuse', 'rerun'")
    # factors
    ft = data.get("factors", {})
    if not isinstance(ft, dict) or not ft:
        raise UserError("[factors] needs at least one factor, e.g. [factors.\"card.CVAL\"] low = ..., high = ...")
    factors, limits = [], {}
    for fname, spec in ft.items():
        where = f"factors.{fname!r}"
        if not isinstance(spec, dict):
            raise UserError(f"{where} must be a table with low and high")
        _check_keys(spec, FACTOR_KEYS, where)
        if "low" not in spec or "high" not in spec:
            raise UserError(f"{where}: low and high are required")
        lo = _num(spec["low"], f"{where}.low")
        hi = _num(spec["high"], f"{where}.high")
        if not lo < hi:
            raise UserError(f"{where}: low = {lo:g} must be < high = {hi:g}")
        factors.append(Factor(fname, lo, hi, str(spec.get("unit", "")), str(spec.get("label", ""))))
        lim = spec.get("limits")
        if lim is not None:
            if not (isinstance(lim, list) and len(lim) == 2):
                raise UserError(f"{where}.limits = {lim!r} must be [min, max]")
            a, b = (_num(v, f"{where}.limits") for v in lim)
            if not (a <= lo and hi <= b and a < b):
                raise UserError(f"{where}.limits = [{a:g}, {b:g}] must contain [low, high] = [{lo:g}, {hi:g}]")
            limits[fname] = (a, b)
    # responses
    rt = data.get("responses", {})
    if not isinstance(rt, dict) or not rt:
        raise UserError("[responses] needs at least one response with a target")
    responses = []
    for rname, spec in rt.items():
        where = f"responses.{rname}"
        if not isinstance(spec, dict):
            raise UserError(f"{where} must be a table")
        _check_keys(spec, RESPONSE_KEYS, where)
        goal = spec.get("goal", "target")
        if goal not in ("target", "maximize", "minimize"):
            raise UserError(f"{where}.goal = {goal!r}; allowed: target, maximize, minimize")
        target = spec.get("target")
        if goal == "target":
            if target is None:
                raise UserError(f"{where}: target is required for goal = 'target'")
            target = _num(target, f"{where}.target")
        r = Response(rname, goal, target, _num(spec.get("tolerance", 0.02), f"{where}.tolerance", 0, 1, lo_inc=False),
                     _num(spec.get("weight", 1.0), f"{where}.weight", 0, math.inf, lo_inc=False),
                     None if spec.get("low") is None else _num(spec["low"], f"{where}.low"),
                     None if spec.get("high") is None else _num(spec["high"], f"{where}.high"),
                     str(spec.get("unit", "")),
                     {k: spec[k] for k in ("test", "args", "quantity") if k in spec})
        if r.low is not None and r.high is not None and not r.low < r.high:
            raise UserError(f"{where}: low = {r.low:g} must be < high = {r.high:g}")
        responses.append(r)
    runner = make_runner(runner_spec, {r.name: r.runner for r in responses}, data.get("runner", {}),
                         base_dir=source.parent if source is not None else None)
    runner.validate(factors)
    sub = {t: dict(data.get(t, {})) for t in ("screen", "ascent", "rsm", "optimise", "verify", "dask")}
    _check_stage_options(sub, factors, responses)
    out = st.get("out")
    return Study(name=name, runner_spec=runner_spec, runner=runner, factors=factors, limits=limits,
                 responses=responses, stages=list(stages), seed=seed, replicates=replicates,
                 out=Path(out) if out else Path("results") / "calibrate" / name, source=source,
                 description=str(st.get("description", "")), **sub)


def _check_stage_options(sub, factors, responses):
    s = sub["screen"]
    if "runs" in s:
        _num(s["runs"], "screen.runs", 4, 10000, integer=True)
    if "centre" in s:
        _num(s["centre"], "screen.centre", 0, 1000, integer=True)
    if "keep" in s:
        _num(s["keep"], "screen.keep", 1, len(factors), integer=True)
    if s.get("design", "plackett_burman") not in ("plackett_burman", "two_level"):
        raise UserError(f"screen.design = {s['design']!r}; allowed: plackett_burman, two_level")
    a = sub["ascent"]
    if "steps" in a:
        _num(a["steps"], "ascent.steps", 1, 100, integer=True)
    if "step" in a:
        _num(a["step"], "ascent.step", 0, 10, lo_inc=False)
    if "response" in a and a["response"] not in [r.name for r in responses]:
        names = [r.name for r in responses]
        c = difflib.get_close_matches(a["response"], names, n=1)
        raise UserError(f"ascent.response = {a['response']!r} is not a response" + (f" (did you mean {c[0]!r}?)" if c else ""))
    r = sub["rsm"]
    if r.get("design", "auto") not in ("auto", "box_behnken", "central_composite", "full_factorial"):
        raise UserError(f"rsm.design = {r['design']!r}; allowed: auto, box_behnken, central_composite, full_factorial")
    if "centre" in r:
        _num(r["centre"], "rsm.centre", 0, 1000, integer=True)
    if "alpha_out" in r:
        _num(r["alpha_out"], "rsm.alpha_out", 0, 1, lo_inc=False)
    o = sub["optimise"]
    if "restarts" in o:
        _num(o["restarts"], "optimise.restarts", 1, 10000, integer=True)
    v = sub["verify"]
    if "rounds" in v:
        _num(v["rounds"], "verify.rounds", 1, 50, integer=True)
    if "shrink" in v:
        _num(v["shrink"], "verify.shrink", 0, 1, lo_inc=False)
    if "points" in v:
        _num(v["points"], "verify.points", 1, 100, integer=True)
    d = sub["dask"]
    if "workers" in d:
        _num(d["workers"], "dask.workers", 0, 4096, integer=True)
