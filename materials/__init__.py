"""Constitutive models for spgfem: numba kernels with one signature, cards, material-point driver.

This package imports neither ``spgfem`` nor ``geometry``. See :mod:`materials.registry` for the
kernel signature shared by every model.
"""
from .registry import MaterialCardError, MaterialModel, N_DIAG, get, names, register
from . import elastic  # noqa: F401  (registers "elastic")

__all__ = ["MaterialCardError", "MaterialModel", "N_DIAG", "get", "names", "register"]
