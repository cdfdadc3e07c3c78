"""Stiffness damping β K of an FEM part (spgfem.fem.damping): the verification case C6 (force
−β K v against scikit-fem's stiffness, a mode decaying at ζ = βω/2, the energy balance with the
damping booked apart), the stable step √(Δt² + β²) − β, and misuse refused."""
from __future__ import annotations

import numpy as np
import pytest

from spgfem.errors import ModelError, UserError
from spgfem.fem import FEMPart
from spgfem.fem.damping import StiffnessDamping, beta_from_critical_fraction, damped_stable_dt, undamped_step_for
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


def test_stable_step_formula_and_its_inverse():
    """√(Δt² + β²) − β = Δt(√(1 + ζ²) − ζ) at ζ = β/Δt; √(t² + 2tβ) undoes it; the provider reports it."""
    assert damped_stable_dt(1.0, 0.0) == 1.0
    z = 0.1
    assert np.isclose(damped_stable_dt(1.0, z), np.sqrt(1 + z * z) - z)
    assert np.isclose(damped_stable_dt(undamped_step_for(2e-5, 3e-6), 3e-6), 2e-5, rtol=1e-14)
    X, cells, _ = box_mesh((1.0, 1.3, 0.7), (3, 2, 4), cell_type="tetra")
    part = FEMPart(X, cells, "tetra", ELASTIC)
    damp = StiffnessDamping(part, 0.3 * part.stable_dt())
    assert np.isclose(damp.stable_dt(), damped_stable_dt(part.stable_dt(), damp.beta))
    st = new_state(X)
    st.v[:] = np.random.default_rng(1).standard_normal(X.shape) * 1e-3
    sim = Simulation(st, [part, damp], tssfac=0.9)
    sim.run(n_steps=50)
    # the step lags the geometry by one step (as LS-DYNA's): equal to round-off at these strains
    assert sim.dt == pytest.approx(0.9 * damp.stable_dt(), rel=1e-5)
    assert sim.dt < 0.8 * 0.9 * part.stable_dt()       # (√1.09 − 0.3 = 0.744 of the undamped step)


@pytest.mark.parametrize("ratio, grows", [(0.98, False), (1.04, True)])
def test_fixed_step_at_the_damped_bound_of_the_highest_mode(ratio, grows):
    """At a fixed step just under the exact damped bound √(Δt_c² + β²) − β (Δt_c = 2/ω_max of the
    lumped-mass, scikit-fem-stiffness block) the motion decays; just over it, the top mode grows."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as sla

    from spgfem.fem.static import stiffness

    X, cells, _ = box_mesh((1.0, 1.3, 0.7), (3, 2, 4), cell_type="tetra")
    part = FEMPart(X, cells, "tetra", ELASTIC)
    K, nd = stiffness(X, cells, "tetra", 1e6, 0.3)
    m = np.zeros(K.shape[0])
    for c in range(3):
        m[nd[c]] = part.mass_loc
    Mi = sp.diags(1 / np.sqrt(m))
    dt_c = 2.0 / np.sqrt(sla.eigsh(Mi @ K @ Mi, k=1, which="LA", tol=1e-12)[0][0])
    beta = 0.2 * dt_c
    damp = StiffnessDamping(part, beta)
    st = new_state(X)
    st.v[:] = np.random.default_rng(5).standard_normal(X.shape) * 1e-9   # excites every mode; linear
    v0 = np.abs(st.v).max()
    sim = Simulation(st, [part, damp], dt=ratio * damped_stable_dt(dt_c, beta), allow_unstable_dt=True)
    sim.run(n_steps=40 if grows else 3000)   # unstable: ×1.2 a step, the block inverts by step 100
    amp = np.abs(st.v).max() / v0
    assert (amp > 100.0) if grows else (amp < 1.0), amp


def test_critical_fraction_to_beta():
    assert beta_from_critical_fraction(0.05, 2e-5) == pytest.approx(1e-6)
    with pytest.raises(UserError, match="COEF"):
        beta_from_critical_fraction(-0.1, 1e-5)
    with pytest.raises(UserError, match="critical step"):
        beta_from_critical_fraction(0.1, 0.0)


def _one_step_damping_force(part, v, beta=1e-4, dt=1e-4):
    """The damping force after one step of the velocity v from the reference."""
    damp = StiffnessDamping(part, beta)
    st = new_state(part.X)
    part.initialize(st)
    st.u[:] = dt * v
    st.dt = dt
    part.add_forces(st, np.zeros_like(part.X))
    f = np.zeros_like(part.X)
    damp.add_forces(st, f)
    return f


def test_eroded_elements_get_no_damping_force():
    """An inactive (eroded) element adds nothing: the force equals that of the mesh without it."""
    X, cells, _ = box_mesh((1.0, 1.3, 0.7), (3, 2, 4), cell_type="tetra")
    v = np.random.default_rng(6).standard_normal(X.shape) * 1e-6
    eroded = FEMPart(X, cells, "tetra", ELASTIC)
    eroded.active[0] = False
    f_eroded = _one_step_damping_force(eroded, v)
    f_all = _one_step_damping_force(FEMPart(X, cells, "tetra", ELASTIC), v)
    ref = _one_step_damping_force(FEMPart(X, cells[1:], "tetra", ELASTIC), v)
    assert np.abs(f_eroded - ref).max() <= 1e-12 * np.abs(ref).max()
    assert np.abs(f_all - ref).max() > 1e-3 * np.abs(ref).max()   # element 0 does contribute when active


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
    # also once the part has stepped: the damping would read the previous step's increments
    part = FEMPart(X, cells, "tetra", ELASTIC)
    damp = StiffnessDamping(part, 1e-6)
    st = new_state(X)
    Simulation(st, [part], tssfac=0.9).run(n_steps=3)
    with pytest.raises(ModelError, match="not been evaluated at step 3"):
        Simulation(st, [damp, part], tssfac=0.9).run(n_steps=1)
