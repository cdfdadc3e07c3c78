"""Penalty normal force, viscous contact damping and Coulomb friction of one contact point (numba).

Used by :class:`spgfem.contact.RigidTool` (node ↔ tool surface) and
:class:`spgfem.contact.ParticleContact` (particle ↔ particle). For a contact with penetration
δ = −g > 0 (m), outward unit normal n of the *other* body (the force on the node is along +n),
penalty stiffness k (N/m), relative velocity v_r = v_node − v_other (m/s), node mass m (kg):

  normal:    f_n = max(k δ − c v_n, 0),  v_n = v_r·n,  c = (VDC/100)·2√(k m)      (VDC: % of critical)
  tangent:   v_t = v_r − v_n n,   μ = FD + (FS − FD)·exp(−DC |v_t|)
             predictor  f_t* = P_n(f_t,old) − k Δt v_t    (P_n: the old tangential force turned into the
                        current tangent plane, its magnitude kept)
             return     f_t = f_t*·min(1, μ f_n / |f_t*|)          (the friction cone |f_t| ≤ μ f_n)
  force on the node:    f = f_n n + f_t

The tangential spring state f_t is kept per contact point and reset to zero when the contact opens.
``dissipated`` returns −f_t·v_t Δt when the point slides (the return was active), else 0 — the
friction work turned into heat in this step (J); the stick part is elastic spring storage.
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def penalty_friction(delta, nx, ny, nz, vrx, vry, vrz, k, c_damp, fs, fd, dc, dt, ft, out_f):
    """Contact force of one point (see the module docstring); ``ft`` (3,) is the tangential spring
    state, updated in place; the force on the node is written into ``out_f`` (3,).
    Returns (f_n, dissipated friction work in this step)."""
    vn = vrx * nx + vry * ny + vrz * nz
    fn = k * delta - c_damp * vn
    if fn < 0.0:
        fn = 0.0
    vtx = vrx - vn * nx
    vty = vry - vn * ny
    vtz = vrz - vn * nz
    vt = math.sqrt(vtx * vtx + vty * vty + vtz * vtz)
    # old tangential force turned into the current tangent plane, magnitude kept
    fo = math.sqrt(ft[0] * ft[0] + ft[1] * ft[1] + ft[2] * ft[2])
    px, py, pz = 0.0, 0.0, 0.0
    if fo > 0.0:
        dn = ft[0] * nx + ft[1] * ny + ft[2] * nz
        px = ft[0] - dn * nx
        py = ft[1] - dn * ny
        pz = ft[2] - dn * nz
        pm = math.sqrt(px * px + py * py + pz * pz)
        if pm > 0.0:
            s = fo / pm
            px *= s
            py *= s
            pz *= s
    tx = px - k * dt * vtx
    ty = py - k * dt * vty
    tz = pz - k * dt * vtz
    mu = fd + (fs - fd) * math.exp(-dc * vt)
    tm = math.sqrt(tx * tx + ty * ty + tz * tz)
    lim = mu * fn
    diss = 0.0
    if tm > lim:
        s = lim / tm if tm > 0.0 else 0.0
        tx *= s
        ty *= s
        tz *= s
        diss = -(tx * vtx + ty * vty + tz * vtz) * dt
    ft[0] = tx
    ft[1] = ty
    ft[2] = tz
    out_f[0] = fn * nx + tx
    out_f[1] = fn * ny + ty
    out_f[2] = fn * nz + tz
    return fn, diss


def friction_coefficient(fs: float, fd: float, dc: float, vt):
    """μ(|v_t|) = FD + (FS − FD)·exp(−DC |v_t|) (numpy, for reports and tests)."""
    import numpy as np

    return fd + (fs - fd) * np.exp(-dc * np.abs(vt))
