"""Stiffness damping β K of an FEM part (spgfem.fem.damping): the verification case C6 (force
−β K v against scikit-fem's stiffness, a mode decaying at ζ = βω/2, the energy balance with the
damping booked apart), the stable step √(Δt² + β²) − β, and misuse refused."""
from __future__ import annotations

import numpy as np
import pytest

from spgfem.errors import ModelError, UserError
from spgfem.fem import FEMPart
from spgfem.fem.damping import (StiffnessDamping, beta_from_critical_fraction, damped_stable_dt,
                                max_critical_fraction)
from spgfem.integrator import Simulation, new_state
from spgfem.model import box_mesh

ELASTIC = {"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3}

pytestmark = pytest.mark.usefixtures("one_thread")


def test_verification_case(tmp_path):
    from verification.harness import run_case

    rows = run_case("C6_stiffness_damping", out_dir=tmp_path, quick=True)
    assert len(rows) == 6 and all(r.status == "passed" for r in rows), [(r.quantity, r.measured, r.reference)
                                                                         for r in rows]


def test_undamped_block_keeps_its_energy():
    """The same decay with β = 0 fits ζ ≈ 0: the measured decay is the damping's, not the scheme's."""
    from verification.C6_stiffness_damping import free_decay

    _, z_fit, bal, _, e = free_decay(0.0, 3)
    assert abs(z_fit) < 1e-4 and bal < 2e-3 and abs(e[-1] - 1.0) < 2e-3


def test_stable_step_with_damping():
    """√(Δt² + β²) − β: exact for a single mode, reported by the provider, respected by the integrator."""
    assert damped_stable_dt(1.0, 0.0) == 1.0
    z = 0.1
    assert np.isclose(damped_stable_dt(1.0, z), np.sqrt(1 + z * z) - z)
    assert np.isclose(max_critical_fraction(np.sqrt(1 + z * z) - z), z)
    X, cells, _ = box_mesh((1.0, 1.3, 0.7), (3, 2, 4), cell_type="tetra")
    part = FEMPart(X, cells, "tetra", ELASTIC)
    beta = 0.3 * part.stable_dt()
    damp = StiffnessDamping(part, beta)
    assert np.isclose(damp.stable_dt(), damped_stable_dt(part.stable_dt(), beta))
    st = new_state(X)
    st.v[:] = np.random.default_rng(1).standard_normal(X.shape) * 1e-3
    sim = Simulation(st, [part, damp], tssfac=0.9)
    sim.run(n_steps=200)
    # the step lags the geometry by one step (as LS-DYNA's): equal to round-off at these strains
    assert sim.dt == pytest.approx(0.9 * damp.stable_dt(), rel=1e-5)
    assert sim.dt < 0.8 * 0.9 * part.stable_dt()       # (√1.09 − 0.3 = 0.744 of the undamped step)
    assert np.isfinite(st.u).all() and np.abs(st.u).max() < 1e-3   # dissipates, does not blow up


def test_critical_fraction_to_beta():
    assert beta_from_critical_fraction(0.05, 2e-5) == pytest.approx(1e-6)
    with pytest.raises(UserError, match="COEF"):
        beta_from_critical_fraction(-0.1, 1e-5)
    with pytest.raises(UserError, match="step ratio"):
        max_critical_fraction(1.2)


def test_misuse_is_refused():
    X, cells, _ = box_mesh((1.0, 1.3, 0.7), (3, 2, 4), cell_type="tetra")
    part = FEMPart(X, cells, "tetra", ELASTIC)
    with pytest.raises(UserError, match="beta"):
        StiffnessDamping(part, -1e-6)
    with pytest.raises(ModelError, match="not an FEMPart"):
        StiffnessDamping(object(), 1e-6)
    damp = StiffnessDamping(part, 1e-6)
    st = new_state(X)
    with pytest.raises(ModelError, match="must follow its part"):
        Simulation(st, [damp, part], tssfac=0.9).run(n_steps=2)
