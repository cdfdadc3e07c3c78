"""Virtual laboratory (issue #9): the standard root–soil tests as ready rigs.

Each rig is a module ``spgfem.lab.<rig>`` with ``NAME``, ``TITLE``, a ``Config`` dataclass (SI,
``validate()`` raising :class:`spgfem.errors.UserError`), ``add_arguments(parser)``,
``config_from_args(args)``, ``run(cfg, out_dir, progress=True) -> dict`` (writes ``<NAME>.csv``,
``<NAME>.png``, ``summary.json`` and a VTU/PVD series) and ``response(values) -> dict`` for
``spgfem calibrate`` (``runner = "python:spgfem.lab.<rig>:response"``).

Shared helpers live in :mod:`spgfem.lab.common`. Run a rig from the CLI with ``spgfem lab RIG``,
from Python with ``spgfem.lab.load(RIG).run(cfg, out_dir)``.
"""
from __future__ import annotations

import importlib

from spgfem.errors import UserError

RIGS = {
    "direct_shear": "spgfem.lab.direct_shear",
    "compression": "spgfem.lab.compression",
    "root_tension": "spgfem.lab.root_tension",
    "root_shear": "spgfem.lab.root_shear",
    "pullout": "spgfem.lab.pullout",
    "composite_box": "spgfem.lab.composite_box",
}


def load(name: str):
    """Import and return the module of rig ``name`` (lazy: only the rig asked for is imported).

    Raises :class:`UserError` for an unknown name; an ImportError of the rig module propagates
    (``spgfem lab --list`` reports it as the reason the rig is unavailable).
    """
    if name not in RIGS:
        import difflib

        close = difflib.get_close_matches(name, list(RIGS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UserError(f"lab: unknown rig {name!r}{hint}; rigs: {', '.join(RIGS)}")
    return importlib.import_module(RIGS[name])
