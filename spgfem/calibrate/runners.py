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
* ``"case:PATH"`` — a full simulation case file; refused for now (the blade shear simulation that
  would provide its responses is a later issue).
"""
from __future__ import annotations

import difflib
import importlib
import inspect
import itertools
import math

from spgfem.errors import UserError

POINT_TESTS_DEFAULT = {"axial_strain": 0.02, "n_steps": 200}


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
        k = len(factors)
        corners = itertools.product(*[(f.low, f.high) for f in factors]) if k <= 8 else \
            [tuple(getattr(g, side) if g is f else g.centre for g in factors) for f in factors for side in ("low", "high")]
        for corner in corners:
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


def make_runner(spec: str, responses: dict[str, dict], runner_table: dict | None = None):
    """The runner named by a study's ``runner`` (module docstring)."""
    runner_table = runner_table or {}
    if not isinstance(spec, str) or not spec:
        raise UserError(f"study.runner = {spec!r}: expected 'material_point', 'python:module:function' or 'case:PATH'")
    if spec == "material_point":
        return MaterialPointRunner(runner_table.get("card"), responses)
    if spec.startswith("python:"):
        return PythonRunner(spec, responses)
    if spec.startswith("case:"):
        raise UserError(f"study.runner = {spec!r}: the 'case' runner (full simulation case files with factors "
                        "mapped onto card fields) is not available yet — the blade shear simulation whose "
                        "responses it would report is a later issue; use 'material_point' or 'python:module:function'")
    raise UserError(f"study.runner = {spec!r} is unknown{_closest(spec, ['material_point'])}; "
                    "expected 'material_point', 'python:module:function' or 'case:PATH'")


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
