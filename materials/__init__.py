"""Constitutive models for spgfem: numba kernels with one signature, cards, material-point driver.

This package imports neither ``spgfem`` nor ``geometry``. See :mod:`materials.registry` for the
kernel signature shared by every model.

Models (``materials.get(name)``): ``elastic``, ``fhwa_soil`` (:mod:`materials.fhwa`),
``mohr_coulomb`` (:mod:`materials.mohr_coulomb`), ``plastic_kinematic`` and ``isotropic_plastic``
(:mod:`materials.plastic`), ``rigid`` (:mod:`materials.rigid`). Erosion add-on:
:mod:`materials.erosion`. Published cards: :mod:`materials.library`. Material-point driver:
:mod:`materials.point_driver`.
"""
from .registry import (MaterialCardError, MaterialModel, N_DIAG, count_unconverged, get, load_card, names,
                       plastic_fraction, register)
from . import elastic  # noqa: F401  (registers "elastic")
from . import mohr_coulomb  # noqa: F401
from . import plastic  # noqa: F401
from . import rigid  # noqa: F401
from . import fhwa  # noqa: F401
from . import erosion  # noqa: F401
from . import library  # noqa: F401  (published cards)
from . import point_driver  # noqa: F401  (material-point driver)

__all__ = ["MaterialCardError", "MaterialModel", "N_DIAG", "count_unconverged", "get", "load_card", "names",
           "plastic_fraction", "register"]
