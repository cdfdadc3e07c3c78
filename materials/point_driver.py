"""Material-point driver: exercise any registered model on one point, without the solver.

Sign conventions: the arrays (``stress``, ``strain``) are tension positive, Voigt order
[xx, yy, zz, xy, yz, zx], tensor (not engineering) shear strains, SI units. The *arguments* of the
soil-test paths (``confinement``, ``axial_strain``) and the derived properties ``axial_strain``,
``q`` and ``p`` are compression positive, as in the laboratory: axis z is the axial direction,

    axial_strain = −(ε_zz − ε_zz,0),   q = ½(σ_xx + σ_yy) − σ_zz,   p = −(σ_xx + σ_yy + σ_zz)/3.

Paths
-----
* :func:`triaxial` — isotropic consolidation to ``confinement`` (stress controlled, 10 steps), then
  axial compression at constant lateral stress σ_xx = σ_yy = −confinement.
* :func:`unconfined` — triaxial with zero confinement.
* :func:`constrained` — oedometer: axial compression, lateral strains zero.
* :func:`simple_shear` — ε_zx = γ/2 (engineering shear strain γ), all other strains zero.
* :func:`uniaxial` — axial strain history (tension positive), lateral stresses zero (B4).
* :func:`strain_path` — arbitrary strain-increment history (all components strain controlled).
* :func:`mixed_path` — the general engine: per step, components in ``stress_mask`` are stress
  controlled and the others strain controlled.

Mixed control: in each step the unknown strain increments x of the stress-controlled components
solve r(x) = σ_u(σ_n, Δε(x)) − σ_u,target = 0 by Newton iterations with a forward-difference
tangent (all perturbed states are evaluated in one kernel call, as a batch of points), starting
from the elastic predictor; if Newton stalls, a fixed-point iteration with the elastic tangent
takes over. Convergence: ‖r‖∞ ≤ 1e-8 (‖σ_n‖∞ + 2G‖Δε‖∞) + 1e-6 Pa. Steps that do not converge are
counted in :attr:`PointResult.driver_unconverged` (never hidden).
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from .registry import MaterialCardError, MaterialModel, N_DIAG, get


@dataclass
class PointResult:
    """Histories of one material point (row 0 = initial state of the path)."""

    model: str
    stress: np.ndarray            # (n+1, 6) Pa, tension positive
    strain: np.ndarray            # (n+1, 6) tensor strain, tension positive
    hist: np.ndarray              # (n+1, n_hist)
    diag: np.ndarray              # (n+1, 3): plastic flag (0/1, 2 = return not converged), iterations, residual
    history_names: tuple = ()
    driver_unconverged: int = 0   # steps whose mixed-control Newton did not converge
    card: dict = field(default_factory=dict)

    @property
    def axial_strain(self) -> np.ndarray:
        """Axial (z) strain from the start of the path, compression positive."""
        return -(self.strain[:, 2] - self.strain[0, 2])

    @property
    def q(self) -> np.ndarray:
        """Deviator q = ½(σ_xx + σ_yy) − σ_zz, Pa (compression positive)."""
        return 0.5 * (self.stress[:, 0] + self.stress[:, 1]) - self.stress[:, 2]

    @property
    def p(self) -> np.ndarray:
        """Mean pressure p = −tr σ / 3, Pa (compression positive)."""
        return -(self.stress[:, 0] + self.stress[:, 1] + self.stress[:, 2]) / 3.0

    @property
    def peak_q(self) -> float:
        return float(np.max(self.q))

    @property
    def von_mises(self) -> np.ndarray:
        s = self.stress
        m = (s[:, 0] + s[:, 1] + s[:, 2]) / 3.0
        j2 = 0.5 * ((s[:, 0] - m) ** 2 + (s[:, 1] - m) ** 2 + (s[:, 2] - m) ** 2) + s[:, 3] ** 2 + s[:, 4] ** 2 + s[:, 5] ** 2
        return np.sqrt(3.0 * j2)

    @property
    def kernel_unconverged(self) -> int:
        """Steps whose stress return did not reach the surface (diag flag 2)."""
        return int(np.sum(self.diag[:, 0] >= 1.5))

    def hist_column(self, name: str) -> np.ndarray:
        return self.hist[:, self.history_names.index(name)]


@contextmanager
def _one_thread():
    """Run the (parallel) kernels on one thread: a driver batch has ≤ 7 points, and waking the
    other workers per call costs far more than the update (20× slower on a loaded machine)."""
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(n)


def resolve(card) -> tuple[MaterialModel, dict, np.ndarray]:
    """(model, validated card, params) from a card dict with a ``model`` key or a library name."""
    if isinstance(card, str):
        from . import library

        card = library.load(card)
    if not isinstance(card, dict) or "model" not in card:
        raise MaterialCardError("point driver: the card must be a dict with a 'model' key (or a library card name)")
    model = get(str(card["model"]))
    if model.extras.get("rigid"):
        raise MaterialCardError(f"point driver: model {model.name!r} is rigid and has no constitutive response to test")
    body = {k: v for k, v in card.items() if k != "model"}
    valid = model.validate(body)
    return model, valid, model.pack(body)


def _elastic_matrix(K: float, G: float) -> np.ndarray:
    lam = K - 2.0 * G / 3.0
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[[0, 1, 2], [0, 1, 2]] += 2.0 * G
    C[[3, 4, 5], [3, 4, 5]] = 2.0 * G
    return C


def mixed_path(card, deps_ctrl, stress_target=None, stress_mask=None, *, stress0=None, strain0=None,
               hist0=None, dt: float = 1.0, max_newton: int = 25, max_fixed: int = 400) -> PointResult:
    with _one_thread():
        return _mixed_path(card, deps_ctrl, stress_target, stress_mask, stress0=stress0, strain0=strain0,
                           hist0=hist0, dt=dt, max_newton=max_newton, max_fixed=max_fixed)


def _mixed_path(card, deps_ctrl, stress_target=None, stress_mask=None, *, stress0=None, strain0=None,
                hist0=None, dt: float = 1.0, max_newton: int = 25, max_fixed: int = 400) -> PointResult:
    """General mixed stress/strain-controlled path (module docstring).

    deps_ctrl : (n, 6) strain increments of the strain-controlled components (others ignored).
    stress_target : (n, 6) stress at the end of each step for the stress-controlled components.
    stress_mask : (6,) bool, True where stress controlled.
    """
    model, valid, params = resolve(card)
    deps_ctrl = np.atleast_2d(np.asarray(deps_ctrl, dtype=np.float64))
    n = deps_ctrl.shape[0]
    if deps_ctrl.shape[1] != 6:
        raise MaterialCardError(f"point driver: strain increments must have 6 columns, got {deps_ctrl.shape[1]}")
    mask = np.zeros(6, bool) if stress_mask is None else np.asarray(stress_mask, bool)
    if stress_target is None:
        stress_target = np.zeros((n, 6))
    stress_target = np.asarray(stress_target, dtype=np.float64)
    u = np.flatnonzero(mask)
    nu = u.size
    K = model.bulk_modulus(valid)
    G = model.shear_modulus(valid)
    C = _elastic_matrix(K, G)
    nh = model.n_hist
    stress = np.zeros((n + 1, 6))
    strain = np.zeros((n + 1, 6))
    hist = np.zeros((n + 1, nh))
    diag = np.zeros((n + 1, N_DIAG))
    if stress0 is not None:
        stress[0] = stress0
    if strain0 is not None:
        strain[0] = strain0
    if hist0 is not None:
        hist[0] = hist0
    m = nu + 1
    b_stress = np.zeros((m, 6))
    b_hist = np.zeros((m, nh))
    b_deps = np.zeros((m, 6))
    b_spin = np.zeros((m, 3))
    b_diag = np.zeros((m, N_DIAG))
    kern = model.kernel
    bad = 0
    Cuu = C[np.ix_(u, u)] if nu else None
    for k in range(n):
        d = deps_ctrl[k].copy()
        d[u] = 0.0
        if nu:
            rhs = stress_target[k, u] - stress[k, u] - C[u] @ d
            d[u] = np.linalg.solve(Cuu, rhs)
        scale_d = max(float(np.max(np.abs(d))), 1e-12)
        tol = 1e-8 * (float(np.max(np.abs(stress[k]))) + 2.0 * G * scale_d) + 1e-6
        converged = nu == 0
        it = 0
        use_fixed = False
        while True:
            b_stress[:] = stress[k]
            b_hist[:] = hist[k]
            b_deps[:] = d
            h = 1e-4 * scale_d + 1e-12
            if nu and not use_fixed:
                for j in range(nu):
                    b_deps[j + 1, u[j]] += h
            kern(b_stress, b_hist, b_deps, b_spin, dt, params, b_diag)
            if nu == 0:
                break
            r = b_stress[0, u] - stress_target[k, u]
            if np.max(np.abs(r)) <= tol:
                converged = True
                break
            it += 1
            if not use_fixed:
                J = (b_stress[1:, u].T - b_stress[0, u][:, None]) / h
                try:
                    dx = np.linalg.solve(J, r)
                    if not np.all(np.isfinite(dx)):
                        raise np.linalg.LinAlgError
                except np.linalg.LinAlgError:
                    dx = np.linalg.solve(Cuu, r)
                d[u] -= dx
                if it >= max_newton:
                    use_fixed = True
            else:
                d[u] -= np.linalg.solve(Cuu, r)
                if it >= max_newton + max_fixed:
                    break
        if not converged:
            bad += 1
        stress[k + 1] = b_stress[0]
        hist[k + 1] = b_hist[0]
        diag[k + 1] = b_diag[0]
        strain[k + 1] = strain[k] + d
    return PointResult(model=model.name, stress=stress, strain=strain, hist=hist, diag=diag,
                       history_names=model.history, driver_unconverged=bad, card=valid)


def _check_steps(n_steps):
    if int(n_steps) != n_steps or n_steps < 1:
        raise MaterialCardError(f"point driver: n_steps = {n_steps!r} must be an integer ≥ 1")
    return int(n_steps)


def _consolidate(card, confinement: float, n: int = 10) -> PointResult:
    tgt = np.zeros((n, 6))
    tgt[:, :3] = -confinement * np.linspace(1.0 / n, 1.0, n)[:, None]
    mask = np.array([True, True, True, False, False, False])
    return mixed_path(card, np.zeros((n, 6)), tgt, mask)


def triaxial(card, confinement: float, axial_strain: float, n_steps: int, *, dt: float = 1.0) -> PointResult:
    """Conventional triaxial compression: consolidate to ``confinement`` (Pa, compression
    positive), then shorten axially by ``axial_strain`` (compression positive) in ``n_steps``
    at constant lateral stress."""
    n = _check_steps(n_steps)
    if not np.isfinite(confinement) or confinement < 0:
        raise MaterialCardError(f"triaxial: confinement = {confinement!r} Pa must be ≥ 0")
    if confinement > 0:
        c0 = _consolidate(card, confinement)
        s0, e0, h0 = c0.stress[-1], c0.strain[-1], c0.hist[-1]
    else:
        s0 = e0 = h0 = None
    deps = np.zeros((n, 6))
    deps[:, 2] = -axial_strain / n
    tgt = np.zeros((n, 6))
    tgt[:, 0] = tgt[:, 1] = -confinement
    mask = np.array([True, True, False, False, False, False])
    return mixed_path(card, deps, tgt, mask, stress0=s0, strain0=e0, hist0=h0, dt=dt)


def unconfined(card, axial_strain: float, n_steps: int, *, dt: float = 1.0) -> PointResult:
    """Unconfined compression (triaxial at zero confinement)."""
    return triaxial(card, 0.0, axial_strain, n_steps, dt=dt)


def constrained(card, axial_strain: float, n_steps: int, *, dt: float = 1.0) -> PointResult:
    """Constrained (oedometric) compression: ε_zz decreases by ``axial_strain``, ε_xx = ε_yy = 0."""
    n = _check_steps(n_steps)
    deps = np.zeros((n, 6))
    deps[:, 2] = -axial_strain / n
    return mixed_path(card, deps, dt=dt)


def simple_shear(card, gamma: float, n_steps: int, *, dt: float = 1.0) -> PointResult:
    """Simple shear to engineering shear strain ``gamma`` (ε_zx = γ/2), all other strains zero."""
    n = _check_steps(n_steps)
    deps = np.zeros((n, 6))
    deps[:, 5] = 0.5 * gamma / n
    return mixed_path(card, deps, dt=dt)


def uniaxial(card, axial_strain_history, *, dt: float = 1.0) -> PointResult:
    """Uniaxial stress: total axial strain ε_zz follows ``axial_strain_history`` (tension positive,
    starting from 0), lateral stresses zero, shear strains zero."""
    e = np.concatenate([[0.0], np.asarray(axial_strain_history, dtype=np.float64).ravel()])
    deps = np.zeros((e.size - 1, 6))
    deps[:, 2] = np.diff(e)
    mask = np.array([True, True, False, False, False, False])
    return mixed_path(card, deps, np.zeros_like(deps), mask, dt=dt)


def strain_path(card, deps_history, *, dt: float = 1.0, dspin=None) -> PointResult:
    """Arbitrary strain-increment history (n, 6), all components strain controlled."""
    deps = np.atleast_2d(np.asarray(deps_history, dtype=np.float64))
    if dspin is None:
        return mixed_path(card, deps, dt=dt)
    model, valid, params = resolve(card)
    n = deps.shape[0]
    spin = np.atleast_2d(np.asarray(dspin, dtype=np.float64))
    stress = np.zeros((n + 1, 6))
    strain = np.zeros((n + 1, 6))
    hist = np.zeros((n + 1, model.n_hist))
    diag = np.zeros((n + 1, N_DIAG))
    s = np.zeros((1, 6))
    h = np.zeros((1, model.n_hist))
    dg = np.zeros((1, N_DIAG))
    with _one_thread():
        for k in range(n):
            model.kernel(s, h, deps[k:k + 1], spin[k:k + 1], dt, params, dg)
            stress[k + 1], hist[k + 1], diag[k + 1] = s[0], h[0], dg[0]
            strain[k + 1] = strain[k] + deps[k]
    return PointResult(model=model.name, stress=stress, strain=strain, hist=hist, diag=diag,
                       history_names=model.history, card=valid)
