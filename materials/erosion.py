"""Erosion add-on (after *MAT_ADD_EROSION), composable with any material model.

A card may carry an ``erosion`` table; each criterion is off when absent or 0 (LS-DYNA's
convention). Field names follow *MAT_ADD_EROSION where it has the criterion:

=======  =====================================================  =========================
field    element erodes when                                    name from
=======  =====================================================  =========================
MXEPS    max principal strain ≥ MXEPS                           *MAT_ADD_EROSION
MNEPS    min principal strain ≤ MNEPS (give a negative value)   *MAT_ADD_EROSION
EFFEPS   effective strain √(2/3 e:e) ≥ EFFEPS (e = dev ε)       *MAT_ADD_EROSION
MXPRES   pressure −tr σ/3 ≥ MXPRES                              *MAT_ADD_EROSION
MNPRES   pressure ≤ MNPRES (give a negative value: tension)     *MAT_ADD_EROSION
SIGP1    max principal stress ≥ SIGP1                           *MAT_ADD_EROSION
SIGVM    von Mises stress ≥ SIGVM                               *MAT_ADD_EROSION
FAIL     effective plastic strain (history ``eps_p``) ≥ FAIL    our choice: *MAT_ADD_EROSION has
                                                                no plastic-strain field; FAIL is
                                                                the *MAT_024 name for it
DTMIN    element stable time step ≤ DTMIN (s)                   our choice (LS-DYNA does this in
                                                                *CONTROL_TIMESTEP / ERODE)
=======  =====================================================  =========================

Model-intrinsic limits are folded in automatically: ``plastic_kinematic.FS`` acts as FAIL (the
smaller wins), ``fhwa_soil.EPSMAX`` as MXEPS and ``fhwa_soil.DAMLEV`` on the history column
``damage`` (D ≥ DAMLEV).

API (for the FEM solid provider, per element/integration point)::

    p = erosion_params(card)                 # float64 array, once per part
    if erosion_active(p):
        n_new = erosion_check(stress, hist, strain, dt_elem, p, flags)

``stress`` (n, 6) Cauchy, ``hist`` (n, n_hist) the model's history, ``strain`` (n, 6) total strain
(tensor shear; pass zeros when no strain criterion is used), ``dt_elem`` (n,) or (1,) element time
step (pass ``[inf]`` when DTMIN is off), ``flags`` (n,) int64, 0 = intact, otherwise the reason code
of :data:`REASONS`; a flagged point stays flagged (erosion is irreversible) and ``n_new`` counts the
points flagged in this call. An eroded element stops contributing force; its mass stays on its nodes.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._tensor import invariants, sym_eigvals3
from .registry import MaterialCardError

INF = float("inf")

FIELDS = ("FAIL", "MXEPS", "MNEPS", "EFFEPS", "MXPRES", "MNPRES", "SIGP1", "SIGVM", "DTMIN")
REASONS = {1: "FAIL (effective plastic strain)", 2: "MXEPS (max principal strain)",
           3: "MNEPS (min principal strain)", 4: "EFFEPS (effective strain)", 5: "MXPRES (max pressure)",
           6: "MNPRES (min pressure)", 7: "SIGP1 (max principal stress)", 8: "SIGVM (von Mises stress)",
           9: "DTMIN (element time step)", 10: "DAMLEV (damage)"}
_NEG = ("MNEPS", "MNPRES")
# params layout
I_EPSP, I_DAM, P_FAIL, P_MXEPS, P_MNEPS, P_EFFEPS, P_MXPRES, P_MNPRES, P_SIGP1, P_SIGVM, P_DTMIN, P_DAMLEV = range(12)
N_PARAMS = 12


def validate(erosion: dict | None, model: str = "erosion") -> dict:
    """Check an ``erosion`` table: known fields, finite numbers, sign (MNEPS, MNPRES ≤ 0, others ≥ 0)."""
    if erosion is None:
        return {}
    if not isinstance(erosion, dict):
        raise MaterialCardError(f"{model}.erosion must be a table of criteria ({', '.join(FIELDS)}), got {erosion!r}")
    import difflib

    out = {}
    for k, v in erosion.items():
        if k not in FIELDS:
            close = difflib.get_close_matches(k, FIELDS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise MaterialCardError(f"{model}.erosion: unknown criterion {k!r}{hint}; known: {', '.join(FIELDS)}")
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise MaterialCardError(f"{model}.erosion.{k} = {v!r} is not a number") from None
        if not math.isfinite(x):
            raise MaterialCardError(f"{model}.erosion.{k} = {x!r} must be finite (0 = off)")
        if k in _NEG and x > 0:
            raise MaterialCardError(f"{model}.erosion.{k} = {x:g} is outside the allowed range (-inf, 0] (0 = off)")
        if k not in _NEG and x < 0:
            raise MaterialCardError(f"{model}.erosion.{k} = {x:g} is outside the allowed range [0, inf) (0 = off)")
        out[k] = x
    return out


def erosion_params(card: dict) -> np.ndarray:
    """Parameter array of the erosion check for a (model-validated) card, model limits folded in."""
    from .registry import get

    model = get(str(card.get("model", "")))
    er = validate(card.get("erosion"), model.name)
    p = np.empty(N_PARAMS)
    p[I_EPSP] = model.history.index("eps_p") if "eps_p" in model.history else -1
    p[I_DAM] = model.history.index("damage") if "damage" in model.history else -1
    big = {P_FAIL: "FAIL", P_MXEPS: "MXEPS", P_EFFEPS: "EFFEPS", P_MXPRES: "MXPRES", P_SIGP1: "SIGP1",
           P_SIGVM: "SIGVM", P_DTMIN: "DTMIN"}
    for i, k in big.items():
        v = er.get(k, 0.0)
        p[i] = v if v > 0 else (-INF if k == "DTMIN" else INF)
    for i, k in ((P_MNEPS, "MNEPS"), (P_MNPRES, "MNPRES")):
        v = er.get(k, 0.0)
        p[i] = v if v < 0 else -INF
    p[P_DAMLEV] = INF
    fs = float(card.get("FS", 0.0)) if model.name == "plastic_kinematic" else 0.0
    if fs > 0:
        p[P_FAIL] = min(p[P_FAIL], fs)
    if model.name == "fhwa_soil":
        if float(card.get("EPSMAX", 0.0)) > 0:
            p[P_MXEPS] = min(p[P_MXEPS], float(card["EPSMAX"]))
        if float(card.get("DINT", 0.0)) > 0 and float(card.get("DAMLEV", 0.0)) > 0:
            p[P_DAMLEV] = float(card["DAMLEV"])
    if p[I_EPSP] < 0 and np.isfinite(p[P_FAIL]):
        raise MaterialCardError(f"{model.name}.erosion.FAIL needs an effective plastic strain; "
                                f"model {model.name!r} has none")
    return p


def erosion_active(p: np.ndarray) -> bool:
    """True when at least one criterion is on."""
    return bool(np.any(np.isfinite(p[P_FAIL:])))


@njit(parallel=True, cache=True)
def erosion_check(stress, hist, strain, dt_elem, params, flags):
    """Flag points that meet a criterion (module docstring); returns the number newly flagged."""
    n = stress.shape[0]
    i_ep = int(params[I_EPSP])
    i_dm = int(params[I_DAM])
    fail = params[P_FAIL]
    mxeps = params[P_MXEPS]
    mneps = params[P_MNEPS]
    effeps = params[P_EFFEPS]
    mxpres = params[P_MXPRES]
    mnpres = params[P_MNPRES]
    sigp1 = params[P_SIGP1]
    sigvm = params[P_SIGVM]
    dtmin = params[P_DTMIN]
    damlev = params[P_DAMLEV]
    need_eps = mxeps < INF or mneps > -INF or effeps < INF
    need_sp = sigp1 < INF
    need_stress = mxpres < INF or mnpres > -INF or sigvm < INF
    nd = dt_elem.shape[0]
    count = 0
    for i in prange(n):
        if flags[i] != 0:
            continue
        r = 0
        if i_ep >= 0 and hist[i, i_ep] >= fail:
            r = 1
        elif need_eps:
            # principal strains e = m + s with Σs = 0, Σs² = e:e (e = dev ε), so every s lies within
            # ±√(2/3 e:e) (= the effective strain): the eigenvalues are computed only where that
            # bound reaches MXEPS or MNEPS (the same flags; ~0.2 M root points a step otherwise)
            m = (strain[i, 0] + strain[i, 1] + strain[i, 2]) / 3.0
            a0 = strain[i, 0] - m
            a1 = strain[i, 1] - m
            a2 = strain[i, 2] - m
            ee = a0 * a0 + a1 * a1 + a2 * a2 + 2.0 * (strain[i, 3] * strain[i, 3] + strain[i, 4] * strain[i, 4]
                                                      + strain[i, 5] * strain[i, 5])
            reach = math.sqrt(2.0 / 3.0 * ee) * (1.0 + 1e-9) + 1e-12 * abs(m)   # rounding margin
            if m + reach >= mxeps or m - reach <= mneps:
                e1, e2, e3 = sym_eigvals3(strain[i, 0], strain[i, 1], strain[i, 2], strain[i, 3], strain[i, 4],
                                          strain[i, 5])
                if e1 >= mxeps:
                    r = 2
                elif e3 <= mneps:
                    r = 3
            if r == 0 and effeps < INF:
                _i1, j2e, _j3, _a, _b, _c = invariants(strain[i, 0], strain[i, 1], strain[i, 2],
                                                       strain[i, 3], strain[i, 4], strain[i, 5])
                if math.sqrt(4.0 / 3.0 * j2e) >= effeps:
                    r = 4
        if r == 0 and need_stress:
            i1, j2, _j3, _a, _b, _c = invariants(stress[i, 0], stress[i, 1], stress[i, 2],
                                                 stress[i, 3], stress[i, 4], stress[i, 5])
            pr = -i1 / 3.0
            if pr >= mxpres:
                r = 5
            elif pr <= mnpres:
                r = 6
            elif math.sqrt(3.0 * j2) >= sigvm:
                r = 8
        if r == 0 and need_sp:
            s1, _s2, _s3 = sym_eigvals3(stress[i, 0], stress[i, 1], stress[i, 2], stress[i, 3], stress[i, 4], stress[i, 5])
            if s1 >= sigp1:
                r = 7
        if r == 0:
            dte = dt_elem[i] if nd == n else dt_elem[0]
            if dte <= dtmin:
                r = 9
            elif i_dm >= 0 and hist[i, i_dm] >= damlev:
                r = 10
        if r != 0:
            flags[i] = r
            count += 1
    return count
