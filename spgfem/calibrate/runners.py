"""Runners: what one design point *is*. A runner maps ``{dotted name: value}`` onto a simulation
and returns ``{response: value}``. Runners are small picklable objects, sent to Dask workers.

``runner`` in a study file:

* ``"material_point"`` — the material-point driver (:mod:`materials.point_driver`) on the study's
  ``[runner.card]`` (any registered model, e.g. ``mohr_coulomb``). Factors are ``card.<FIELD>``
  (LS-DYNA card field names, e.g. ``card.CVAL``, ``card.PHI``). Each response names a driver
  path (``test = "unconfined" | "triaxial" | ...``), its keyword arguments (``args``, e.g.
  ``{ axial_strain = 0.02, n_steps = 200, confinement = 1e5 }``) and the result attribute
  (``quantity``, default ``"peak_q"``, Pa). Shortcut: a response named ``ucs`` with no ``test``
  is the unconfined peak deviator.
* ``"python:module:function"`` — ``function(values: dict) -> dict`` of responses. If the function
  has an attribute ``parameters`` (the dotted names it accepts) or ``responses``, factor and
  response names are checked against them.
* ``"case:PATH"`` — a simulation case file (:class:`CaseRunner`): factors are dotted paths into
  the case (``materials.soil.CVAL``), responses dotted paths into the run's summary; works for any
  case :mod:`spgfem.run_case` can run.
* ``"shear"`` — the in-situ blade shear test (:mod:`spgfem.shear`, :class:`ShearRunner`): the
  ``[runner.shear]`` table holds :class:`spgfem.shear.ShearConfig` fields (``site``,
  ``resolution``, ``speed`` …); factors are ``soil.<FIELD>`` (a field of the inner-soil card, e.g.
  ``soil.COH``, ``soil.PHIMAX``) or ``shear.<field>`` (a numeric ShearConfig field, e.g.
  ``shear.bond_fs``); responses are dotted paths into the run's ``summary.json`` (``quantity``,
  default ``results.<response name>``, e.g. ``max_force_N``, ``mean_force_N``).
"""
from __future__ import annotations

import difflib
import importlib
import inspect
import itertools
import math

from spgfem.errors import UserError

POINT_TESTS_DEFAULT = {"axial_strain": 0.02, "n_steps": 200}


def _corners(factors):
    """The points a runner checks before any run: every corner of the factor box (fields can
    depend on each other), or for more than 8 factors each factor at low/high with the others centred."""
    if len(factors) <= 8:
        return itertools.product(*[(f.low, f.high) for f in factors])
    return [tuple(getattr(g, side) if g is f else g.centre for g in factors) for f in factors for side in ("low", "high")]


def _point_dir(out_root, default_name: str, values: dict):
    """Run directory of one design point: ``<out_root>/<hash of the values>`` (a temporary root when
    the study did not set one)."""
    import hashlib
    import tempfile
    from pathlib import Path

    h = hashlib.sha1(repr(sorted((k, repr(float(v))) for k, v in values.items())).encode()).hexdigest()[:16]
    root = Path(out_root) if out_root else Path(tempfile.gettempdir()) / default_name
    return root / h


def _closest(name, valid) -> str:
    c = difflib.get_close_matches(name, list(valid), n=1)
    return f" (did you mean {c[0]!r}?)" if c else ""


class PythonRunner:
    """``python:module:function`` runner."""

    kind = "python"

    def __init__(self, spec: str, responses: dict[str, dict]):
        try:
            _, module, func = spec.split(":")
        except ValueError:
            raise UserError(f"runner = {spec!r}: expected 'python:module:function'") from None
        if not module or not func:
            raise UserError(f"runner = {spec!r}: expected 'python:module:function'")
        self.spec, self.module, self.func = spec, module, func
        self.responses = list(responses)
        self._fn = None

    @property
    def key(self) -> str:
        return self.spec

    def function(self):
        if self._fn is None:
            try:
                mod = importlib.import_module(self.module)
            except ImportError as exc:
                raise UserError(f"runner {self.spec!r}: module {self.module!r} cannot be imported ({exc})") from None
            fn = getattr(mod, self.func, None)
            if fn is None or not callable(fn):
                names = [n for n in dir(mod) if callable(getattr(mod, n)) and not n.startswith("_")]
                raise UserError(f"runner {self.spec!r}: module {self.module!r} has no function {self.func!r}"
                                f"{_closest(self.func, names)}")
            self._fn = fn
        return self._fn

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_fn"] = None
        return d

    def validate(self, factors) -> None:
        fn = self.function()
        params = getattr(fn, "parameters", None)
        if params is not None:
            for f in factors:
                if f.name not in params:
                    raise UserError(f"factor {f.name!r} is not a parameter of {self.spec}"
                                    f"{_closest(f.name, params)}; valid: {', '.join(sorted(params))}")
        outs = getattr(fn, "responses", None)
        if outs is not None:
            for r in self.responses:
                if r not in outs:
                    raise UserError(f"response {r!r} is not produced by {self.spec}{_closest(r, outs)}; "
                                    f"valid: {', '.join(sorted(outs))}")

    def __call__(self, values: dict) -> dict:
        out = self.function()(dict(values))
        if not isinstance(out, dict):
            raise TypeError(f"{self.spec} returned {type(out).__name__}, expected a dict of responses")
        return out


class MaterialPointRunner:
    """``material_point`` runner over :mod:`materials.point_driver` (module docstring)."""

    kind = "material_point"

    def __init__(self, card: dict, responses: dict[str, dict]):
        if not isinstance(card, dict) or "model" not in card:
            raise UserError("runner material_point: [runner.card] with a 'model' field is required")
        self.card = dict(card)
        self.tests = {}
        for name, r in responses.items():
            test = r.get("test") or ("unconfined" if name == "ucs" else None)
            if test is None:
                raise UserError(f"response {name!r}: runner material_point needs 'test' (a point-driver path, "
                                "e.g. 'unconfined' or 'triaxial')")
            args = dict(POINT_TESTS_DEFAULT)
            args.update(r.get("args", {}))
            self.tests[name] = (test, args, r.get("quantity", "peak_q"))

    @property
    def key(self) -> str:
        items = sorted((k, repr(v)) for k, v in self.card.items())
        tests = sorted((k, v[0], tuple(sorted(v[1].items())), v[2]) for k, v in self.tests.items())
        return f"material_point:{items}:{tests}"

    @staticmethod
    def _driver():
        try:
            from materials import point_driver
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise UserError(f"runner material_point needs materials.point_driver ({exc})") from None
        return point_driver

    def _card_with(self, values: dict) -> dict:
        card = dict(self.card)
        for name, v in values.items():
            head, _, field = name.partition(".")
            if head != "card" or not field:
                raise UserError(f"factor {name!r}: runner material_point takes 'card.<FIELD>' names")
            card[field] = float(v)
        return card

    def validate(self, factors) -> None:
        import materials

        drv = self._driver()
        model = materials.get(self.card["model"])
        for f in factors:
            head, _, field = f.name.partition(".")
            if head != "card" or not field:
                raise UserError(f"factor {f.name!r}: runner material_point takes 'card.<FIELD>' names "
                                f"(fields of the {model.name} card)")
        # the card must be valid at every corner of the factor box (fields can depend on each other)
        for corner in _corners(factors):
            card = self._card_with({f.name: v for f, v in zip(factors, corner)})
            try:
                model.validate({kk: vv for kk, vv in card.items()})
            except materials.MaterialCardError as exc:
                msg = str(exc)
                for f in factors:
                    fld = f.name.split(".", 1)[1]
                    if f"'{fld}'" in msg or f".{fld} " in msg:
                        raise UserError(f"factor {f.name!r} (range [{f.low:g}, {f.high:g}]): {msg}") from None
                raise UserError(f"runner card at factor corner {dict(zip([f.name for f in factors], corner))}: {msg}") from None
        for name, (test, args, quantity) in self.tests.items():
            fn = getattr(drv, test, None)
            paths = [n for n, o in vars(drv).items() if inspect.isfunction(o) and not n.startswith("_")
                     and o.__module__ == drv.__name__ and n not in ("resolve",)]
            if fn is None or test not in paths:
                raise UserError(f"response {name!r}: test = {test!r} is not a point-driver path{_closest(test, paths)}")
            sig = inspect.signature(fn)
            allowed = [p for p in sig.parameters if p != "card"]
            for a in args:
                if a not in allowed:
                    raise UserError(f"response {name!r}: {test} has no argument {a!r}{_closest(a, allowed)}; "
                                    f"arguments: {', '.join(allowed)}")
            missing = [p.name for p in sig.parameters.values() if p.name != "card" and p.default is inspect._empty
                       and p.name not in args]
            if missing:
                raise UserError(f"response {name!r}: {test} needs {', '.join(missing)} in args")
            if not hasattr(drv.PointResult, quantity):
                valid = [n for n in dir(drv.PointResult) if not n.startswith("_")]
                raise UserError(f"response {name!r}: quantity = {quantity!r} is not a point-driver result"
                                f"{_closest(quantity, valid)}")

    def __call__(self, values: dict) -> dict:
        drv = self._driver()
        card = self._card_with(values)
        out = {}
        for name, (test, args, quantity) in self.tests.items():
            res = getattr(drv, test)(card, **args)
            if getattr(res, "kernel_unconverged", 0) or getattr(res, "driver_unconverged", 0):
                raise RuntimeError(f"{test}: {res.kernel_unconverged} kernel and "
                                   f"{getattr(res, 'driver_unconverged', 0)} driver steps did not converge")
            v = getattr(res, quantity)
            out[name] = float(v)
        return out


class CaseRunner:
    """``case:PATH`` runner: a simulation case file (:mod:`spgfem.case`) run by
    :func:`spgfem.run_case.run`, with the factors written into the case by dotted names
    (``materials.soil.CVAL``, ``run.end_time``, ``boundary.1.velocity.0`` — integers index arrays)
    and the responses read from the run's ``summary.json`` by dotted ``quantity`` paths
    (``energies.internal``; default: the response name). Each point runs in its own directory
    ``<study out>/cases/<point id>``; a run that does not complete is a failed point.
    """

    kind = "case"

    def __init__(self, spec: str, responses: dict[str, dict], base_dir=None):
        import tomllib
        from pathlib import Path

        rel = spec[len("case:"):]
        if not rel:
            raise UserError(f"runner = {spec!r}: expected 'case:PATH' (a case file)")
        path = Path(rel)
        if not path.is_absolute() and base_dir is not None and not path.is_file():
            path = Path(base_dir) / path
        if not path.is_file():
            raise UserError(f"runner = {spec!r}: case file {str(path)!r} not found")
        self.spec, self.path = spec, path.resolve()
        self.text = path.read_text()
        try:
            self.data = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as exc:
            raise UserError(f"runner case file {str(path)!r}: not valid TOML ({exc})") from None
        self.quantities = {n: str(r.get("quantity", n)) for n, r in responses.items()}
        for n, r in responses.items():
            extra = [k for k in r if k != "quantity"]
            if extra:
                raise UserError(f"response {n!r}: {extra[0]!r} is not used by the case runner (only 'quantity')")
        self.out_root = None

    @property
    def key(self) -> str:
        import hashlib

        h = hashlib.sha1(self.text.encode()).hexdigest()[:12]
        return f"case:{self.path.name}:{h}:{sorted(self.quantities.items())}"

    @staticmethod
    def _set(data, name: str, value: float, check_only: bool = False):
        parts = name.split(".")
        node = data
        for depth, key in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(parts[:depth]) or "the case file"
            if isinstance(node, list):
                try:
                    idx = int(key)
                except ValueError:
                    raise UserError(f"factor {name!r}: {where} is an array; {key!r} must be an index") from None
                if not -len(node) <= idx < len(node):
                    raise UserError(f"factor {name!r}: index {idx} is outside {where} (length {len(node)})")
                if last:
                    if not check_only:
                        node[idx] = float(value)
                    return
                node = node[idx]
            elif isinstance(node, dict):
                if key not in node:
                    card_field = depth == 2 and parts[0] == "materials" and last
                    if not (card_field and isinstance(node, dict)):
                        raise UserError(f"factor {name!r}: {where} has no field {key!r}{_closest(key, node)}")
                if last:
                    if key in node and isinstance(node[key], (dict, list)):
                        raise UserError(f"factor {name!r}: {name} is a table, not a number")
                    if not check_only:
                        node[key] = float(value)
                    return
                node = node[key]
            else:
                raise UserError(f"factor {name!r}: {where} is a value, not a table")

    def _case(self, values: dict):
        import copy

        from spgfem import case as case_mod

        data = copy.deepcopy(self.data)
        for n, v in values.items():
            self._set(data, n, v)
        c = case_mod.parse(data, source=self.path)
        if c.mesh.file is not None and not c.mesh.file.is_absolute():
            c.mesh.file = self.path.parent / c.mesh.file
        return c

    def validate(self, factors) -> None:
        from spgfem.errors import UserError as _UE

        for f in factors:
            self._set(self.data, f.name, f.low, check_only=True)
        for corner in _corners(factors):
            try:
                self._case(dict(zip([f.name for f in factors], corner)))
            except _UE as exc:
                raise UserError(f"case runner at factor corner {dict(zip([f.name for f in factors], corner))}: "
                                f"{exc}") from None

    def __call__(self, values: dict) -> dict:
        from spgfem import run_case

        c = self._case(values)
        where = _point_dir(self.out_root, "spgfem-calibrate-cases", values)
        summary = run_case.run(c, out_dir=where, progress=False)
        if summary.get("status") != "completed":
            raise RuntimeError(f"case run ended with status {summary.get('status')!r} ({where})")
        return {n: float(_dotted(summary, q, n)) for n, q in self.quantities.items()}


class ShearRunner:
    """``shear`` runner (module docstring). Each point runs in ``<study out>/cases/<point id>`` without
    VTU output; the summary.json of every point stays there (mean force, quasi-static check …)."""

    kind = "shear"

    def __init__(self, table: dict | None, responses: dict[str, dict]):
        import dataclasses

        from spgfem.shear import ShearConfig

        table = dict(table or {})
        fields = {f.name for f in dataclasses.fields(ShearConfig)}
        for k in table:
            if k not in fields:
                raise UserError(f"[runner.shear] {k!r} is not a shear-test field{_closest(k, fields)}; "
                                f"fields: {', '.join(sorted(fields))}")
        self.table = table
        # one speed for every point of the study: the case's default (spgfem.shear.default_speed) when
        # the table gives none, resolved from the table, not per point (a shear.offset factor may cross
        # the stem); named in the key when it is not 0.5 m/s, the default of every case before
        # 2026-12-25, so that a study's finished points of another speed are not reused
        self.default_speed = None   # None also for a bad site or resolution, which config() refuses
        if "speed" not in table:
            case = {k: table[k] for k in ("site", "resolution", "offset") if k in table}
            self.default_speed = ShearConfig(**case).speed
        self.quantities = {}
        for n, r in responses.items():
            extra = [k for k in r if k != "quantity"]
            if extra:
                raise UserError(f"response {n!r}: {extra[0]!r} is not used by the shear runner (only 'quantity')")
            self.quantities[n] = str(r.get("quantity", f"results.{n}"))
        self.out_root = None

    @property
    def key(self) -> str:
        speed = "" if self.default_speed in (None, 0.5) else f":default speed {self.default_speed!r}"
        return f"shear:{sorted((k, repr(v)) for k, v in self.table.items())}:{sorted(self.quantities.items())}{speed}"

    def config(self, values: dict):
        """The ShearConfig of one design point (validated)."""
        import dataclasses

        from spgfem.shear import ShearConfig

        kw = dict(self.table)
        kw.setdefault("vtu", False)
        if self.default_speed is not None:
            kw.setdefault("speed", self.default_speed)
        soil = dict(kw.pop("soil", {}) or {})
        numeric = {f.name for f in dataclasses.fields(ShearConfig)
                   if f.type in ("float", "int", "float | None", "int | None")}
        for name, v in values.items():
            head, _, fld = name.partition(".")
            if head == "soil" and fld:
                soil[fld] = float(v)
            elif head == "shear" and fld:
                if fld not in numeric:
                    raise UserError(f"factor {name!r}: {fld!r} is not a numeric shear-test field"
                                    f"{_closest(fld, numeric)}")
                kw[fld] = float(v)
            else:
                raise UserError(f"factor {name!r}: runner shear takes 'soil.<FIELD>' (inner-soil card) or "
                                "'shear.<field>' (ShearConfig) names")
        kw["soil"] = soil
        return ShearConfig(**kw).validate()

    def validate(self, factors) -> None:
        for corner in _corners(factors):
            values = dict(zip([f.name for f in factors], corner))
            try:
                self.config(values)
            except UserError as exc:
                raise UserError(f"shear runner at factor corner {values}: {exc}") from None

    def __call__(self, values: dict) -> dict:
        from spgfem.shear import run

        cfg = self.config(values)
        where = _point_dir(self.out_root, "spgfem-calibrate-shear", values)
        summary = run(cfg, where, progress=False)
        if summary.get("status") != "completed":
            raise RuntimeError(f"shear run ended with status {summary.get('status')!r} ({where})")
        return {n: float(_dotted(summary, q, n)) for n, q in self.quantities.items()}


def _dotted(summary: dict, path: str, response: str):
    node = summary
    for key in path.split("."):
        if isinstance(node, list):
            node = node[int(key)]
        elif isinstance(node, dict) and key in node:
            node = node[key]
        else:
            keys = list(node) if isinstance(node, dict) else []
            raise KeyError(f"response {response!r}: summary has no {path!r} (at {key!r}{_closest(key, keys)})")
    return node


def make_runner(spec: str, responses: dict[str, dict], runner_table: dict | None = None, base_dir=None):
    """The runner named by a study's ``runner`` (module docstring)."""
    runner_table = runner_table or {}
    if not isinstance(spec, str) or not spec:
        raise UserError(f"study.runner = {spec!r}: expected 'material_point', 'shear', 'python:module:function' "
                        "or 'case:PATH'")
    if spec == "material_point":
        return MaterialPointRunner(runner_table.get("card"), responses)
    if spec.startswith("python:"):
        return PythonRunner(spec, responses)
    if spec.startswith("case:"):
        return CaseRunner(spec, responses, base_dir)
    if spec == "shear":
        return ShearRunner(runner_table.get("shear"), responses)
    raise UserError(f"study.runner = {spec!r} is unknown{_closest(spec, ['material_point', 'shear'])}; "
                    "expected 'material_point', 'shear', 'python:module:function' or 'case:PATH'")


def finite_responses(out: dict, names) -> dict[str, float]:
    """The requested responses as floats; a missing or non-finite one raises (recorded as a failure)."""
    res = {}
    for n in names:
        if n not in out:
            raise KeyError(f"response {n!r} missing from the runner output (it gave {sorted(out)})")
        v = float(out[n])
        if not math.isfinite(v):
            raise ValueError(f"response {n!r} = {v} is not finite")
        res[n] = v
    return res
