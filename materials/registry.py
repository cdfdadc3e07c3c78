"""Registry of constitutive models: card name -> kernel, history layout, packing and validation.

Every model shares ONE kernel signature, used by SPG particles and FEM integration points alike::

    kernel(stress, hist, deps, dspin, dt, params, diag) -> None      (numba, updates in place)

=========  ============  ==================================================================
argument   shape         meaning (SI units)
=========  ============  ==================================================================
stress     (n, 6)        Cauchy stress, Voigt order [xx, yy, zz, xy, yz, zx], Pa, tension +
hist       (n, n_hist)   history variables, layout ``MaterialModel.history``
deps       (n, 6)        strain increment D·dt, *tensor* components [xx, yy, zz, xy, yz, zx]
dspin      (n, 3)        spin increment Ω = W·dt, components [Ω_xy, Ω_yz, Ω_zx], Ω skew
dt         float         time step, s (rate-dependent models)
params     (n_params,)   float64 parameter array from ``MaterialModel.pack(card)``
diag       (n, 3)        out: [plastic flag (0/1), return iterations, final yield residual]
=========  ============  ==================================================================

The kernel first rotates the stress objectively (Jaumann: σ ← σ + Ωσ − σΩ), then applies the
constitutive update for the strain increment.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

N_DIAG = 3
"""Columns of the diagnostics array: plastic flag, iterations, yield residual.

diag[:, 0]: 0 elastic step, 1 plastic step whose return converged, 2 plastic step whose return did
NOT reach the surface within the model's iteration limit (e.g. fhwa_soil INTRMX) — such points must
be counted and reported by the caller (:func:`count_unconverged`), never silently accepted.
diag[:, 1]: return iterations (for mohr_coulomb: the active-set candidate id).
diag[:, 2]: final yield-function residual, normalised by the model's strength scale.
"""


class MaterialCardError(ValueError):
    """A material card field is missing, unknown or out of its allowed range."""


@dataclass(frozen=True)
class MaterialModel:
    """One constitutive model as the solver sees it.

    Attributes
    ----------
    name : card name (``"elastic"``, ``"fhwa_soil"``, ...).
    kernel : numba function with the common signature (module docstring).
    history : names of the history variables, in column order.
    validate : ``validate(card: dict) -> dict`` returns the card with defaults filled, SI units,
        and raises :class:`MaterialCardError` naming field, value and allowed range.
    pack : ``pack(card) -> np.ndarray`` float64 parameter array for the kernel.
    density : ``density(card) -> float`` kg/m³.
    wave_modulus : ``wave_modulus(card) -> float`` elastic P-wave modulus K + 4G/3 in Pa
        (time step, stabilisation, contact stiffness).
    bulk_modulus, shear_modulus : ``f(card) -> float`` in Pa.
    fem_ok, spg_ok : whether the model may be used by FEM / SPG parts.
    """

    name: str
    kernel: Callable
    history: tuple[str, ...]
    validate: Callable[[dict], dict]
    pack: Callable[[dict], np.ndarray]
    density: Callable[[dict], float]
    bulk_modulus: Callable[[dict], float]
    shear_modulus: Callable[[dict], float]
    fem_ok: bool = True
    spg_ok: bool = True
    description: str = ""
    extras: dict[str, Any] = field(default_factory=dict)

    def wave_modulus(self, card: dict) -> float:
        return self.bulk_modulus(card) + 4.0 * self.shear_modulus(card) / 3.0

    @property
    def n_hist(self) -> int:
        return len(self.history)


_REGISTRY: dict[str, MaterialModel] = {}


def register(model: MaterialModel) -> MaterialModel:
    if model.name in _REGISTRY:
        raise ValueError(f"material model {model.name!r} registered twice")
    _REGISTRY[model.name] = model
    return model


def get(name: str) -> MaterialModel:
    """Model registered under ``name``; unknown names raise with the list of known ones."""
    try:
        return _REGISTRY[name]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(name, list(_REGISTRY), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise MaterialCardError(
            f"unknown material model {name!r}{hint}; known: {', '.join(sorted(_REGISTRY))}"
        ) from None


def names() -> list[str]:
    return sorted(_REGISTRY)


def count_unconverged(diag: np.ndarray) -> int:
    """Number of points whose stress return did not converge (diag[:, 0] == 2)."""
    return int(np.count_nonzero(diag[:, 0] >= 1.5))


def plastic_fraction(diag: np.ndarray) -> float:
    """Fraction of points that took a plastic step."""
    return float(np.count_nonzero(diag[:, 0] >= 0.5)) / max(diag.shape[0], 1)


def load_card(card: dict) -> tuple[MaterialModel, dict, np.ndarray]:
    """(model, validated card, packed params) of a card dict carrying its ``model`` name."""
    if not isinstance(card, dict) or "model" not in card:
        raise MaterialCardError("material card must be a table with a 'model' field naming the model")
    model = get(str(card["model"]))
    body = {k: v for k, v in card.items() if k != "model"}
    return model, model.validate(body), model.pack(body)


def check_fields(card: dict, model: str, allowed: dict[str, tuple[float, float, bool, bool]],
                 required: tuple[str, ...], defaults: dict[str, float]) -> dict:
    """Validate a flat numeric card.

    ``allowed`` maps field -> (low, high, low_inclusive, high_inclusive). Unknown fields, missing
    required fields, non-finite or out-of-range values raise :class:`MaterialCardError` with the
    field, the value and the allowed range.
    """
    import difflib

    out = dict(defaults)
    for key, value in card.items():
        if key in ("model", "name", "source", "erosion", "comment"):
            continue
        if key not in allowed:
            close = difflib.get_close_matches(key, list(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise MaterialCardError(f"{model}: unknown card field {key!r}{hint}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise MaterialCardError(f"{model}.{key} = {value!r} is not a number") from None
        lo, hi, lo_inc, hi_inc = allowed[key]
        ok = np.isfinite(v) and (v >= lo if lo_inc else v > lo) and (v <= hi if hi_inc else v < hi)
        if not ok:
            lb = "[" if lo_inc else "("
            rb = "]" if hi_inc else ")"
            raise MaterialCardError(f"{model}.{key} = {v:g} is outside the allowed range {lb}{lo:g}, {hi:g}{rb}")
        out[key] = v
    for key in required:
        if key not in out:
            raise MaterialCardError(f"{model}: required card field {key!r} is missing")
    for key in ("source", "comment", "name"):
        if key in card:
            out[key] = card[key]
    if "erosion" in card:
        from .erosion import validate as _validate_erosion

        out["erosion"] = _validate_erosion(card["erosion"], model)
    out["model"] = model
    return out
