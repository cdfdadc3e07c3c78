"""Closed-form responses for calibration studies (``runner = "python:spgfem.calibrate.analytic:..."``).

:func:`mohr_coulomb_strength` — Mohr–Coulomb strengths of a soil with cohesion c (Pa) and friction
angle φ (rad), compressions positive:

    N_φ = (1 + sinφ)/(1 − sinφ)
    UCS = 2c cosφ/(1 − sinφ) = 2c √N_φ                         (unconfined compression)
    UTS = 2c cosφ/(1 + sinφ)                                   (uniaxial tension, no cut-off)
    q(σ₃) = σ₁f − σ₃ = σ₃(N_φ − 1) + 2c √N_φ                   (triaxial compression at σ₃)

The same closed forms are the reference of VERIFICATION.md B3; here they give a calibration study
a response with a known exact inverse (c, φ from UCS and q(σ₃)).
"""
from __future__ import annotations

import math

from spgfem.errors import UserError

CONFINEMENTS = {"q_50kPa": 50e3, "q_100kPa": 100e3, "q_200kPa": 200e3}


def mohr_coulomb_strength(values: dict) -> dict:
    """Responses ``ucs``, ``uts``, ``q_50kPa``, ``q_100kPa``, ``q_200kPa`` (Pa) from
    ``card.CVAL`` (c, Pa, ≥ 0) and ``card.PHI`` (φ, rad, in [0, π/2))."""
    try:
        c = float(values["card.CVAL"])
        phi = float(values["card.PHI"])
    except KeyError as exc:
        raise UserError(f"mohr_coulomb_strength needs {exc.args[0]!r}") from None
    if not c >= 0:
        raise UserError(f"card.CVAL = {c:g} is outside the allowed range [0, inf)")
    if not 0 <= phi < 0.5 * math.pi:
        raise UserError(f"card.PHI = {phi:g} is outside the allowed range [0, pi/2)")
    s = math.sin(phi)
    n_phi = (1 + s) / (1 - s)
    out = {"ucs": 2 * c * math.cos(phi) / (1 - s), "uts": 2 * c * math.cos(phi) / (1 + s)}
    for name, s3 in CONFINEMENTS.items():
        out[name] = s3 * (n_phi - 1) + 2 * c * math.sqrt(n_phi)
    return out


mohr_coulomb_strength.parameters = ("card.CVAL", "card.PHI")
mohr_coulomb_strength.responses = ("ucs", "uts", *CONFINEMENTS)
