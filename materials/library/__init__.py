"""Published material cards (TOML files next to this module, each naming its source).

``load(name)`` returns the validated card dict (with its ``model`` key) ready for
:func:`materials.registry.load_card` or :mod:`materials.point_driver`; ``names()`` lists the cards;
``path(name)`` gives the file. Cards: ``maize_inner_soil``, ``maize_outer_soil`` (fhwa_soil),
``maize_stem`` (plastic_kinematic), ``maize_root_level_1`` … ``maize_root_level_8``
(isotropic_plastic), ``blade_65Mn`` (rigid). Values: primary paper Tables 1–4.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from ..registry import MaterialCardError, get

_DIR = Path(__file__).resolve().parent


def names() -> list[str]:
    return sorted(p.stem for p in _DIR.glob("*.toml"))


def path(name: str) -> Path:
    p = _DIR / f"{name}.toml"
    if not p.is_file():
        import difflib

        close = difflib.get_close_matches(name, names(), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise MaterialCardError(f"unknown library card {name!r}{hint}; known: {', '.join(names())}")
    return p


def read(file: str | Path) -> dict:
    """Raw (unvalidated) card of a TOML file; refuses a file without a ``model`` field."""
    with open(file, "rb") as fh:
        try:
            raw = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise MaterialCardError(f"card file {file}: {exc}") from None
    if "model" not in raw:
        raise MaterialCardError(f"card file {file}: missing the 'model' field (one of the registered models)")
    return raw


def validated(raw: dict) -> dict:
    model = get(str(raw["model"]))
    body = {k: v for k, v in raw.items() if k != "model"}
    out = model.validate(body)
    out["model"] = model.name
    return out


def load(name: str) -> dict:
    """Validated card of the library card ``name`` (or of a path to a TOML card file)."""
    p = Path(name)
    if p.suffix == ".toml" and p.is_file():
        return validated(read(p))
    return validated(read(path(name)))
