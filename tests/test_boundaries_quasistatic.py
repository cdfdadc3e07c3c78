"""Quasi-static bookkeeping: mass scaling to a target step, the energy-ratio and two-speed checks."""
import numpy as np
import pytest

from spgfem.errors import SimulationError, UserError
from spgfem.quasistatic import (energy_ratio_check, force_difference, loading_rate_scaling, mass_scaling,
                                node_critical_dt, provider_node_dt, quasi_static_verdict)


def test_mass_scaling_formula_and_region_share():
    m = np.array([1.0, 2.0, 1.0, 0.0])
    dt = np.array([1e-4, 4e-4, 2e-4, np.inf])
    ms = mass_scaling(m, dt, 2e-4, tssfac=0.5, region=[0])
    # node 0: (2e-4 / (0.5e-4))^2 - 1 = 15; node 1: (2e-4/2e-4)^2 - 1 = 0; node 2: (2)^2 - 1 = 3
    np.testing.assert_allclose(ms.added_mass, [15.0, 0.0, 3.0, 0.0])
    assert ms.total_added == pytest.approx(18.0)
    assert ms.fraction_in_region == pytest.approx(15.0 / 18.0)
    assert ms.fraction_added == pytest.approx(18.0 / 4.0)
    assert ms.nodes_scaled == 2
    kw = ms.simulation_kwargs()
    assert kw["dt"] == 2e-4 and kw["allow_unstable_dt"]
    with pytest.raises(UserError, match="dt_target"):
        mass_scaling(m, dt, -1.0)
    assert loading_rate_scaling(0.002, 0.2)["factor"] == pytest.approx(100.0)


def _spg_block():
    from spgfem.model import Model, box_mesh
    from spgfem.spg import SPGPart

    X, cells, faces = box_mesh((0.1, 0.1, 0.1), (4, 4, 4))
    m = Model.from_arrays(X, {"s": dict(kind="spg", cell_type="hexahedron", cells=cells,
                                        material={"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3})})
    p = m.parts["s"]
    return m, SPGPart(m.X, p.node_ids, p.cells, "hexahedron", p.material)


def test_mass_scaled_run_is_stable_at_the_target_step_and_unscaled_is_not():
    from spgfem.integrator import Simulation, new_state

    m, spg = _spg_block()
    st = new_state(m.X)
    C = spg.K_bulk + 4 * spg.G_shear / 3
    plain = node_critical_dt(m.X, spg.node_ids, C, spg.rho)
    assert plain.min() == pytest.approx(0.025 / np.sqrt(C / spg.rho), rel=1e-12)  # ℓ/c, ℓ = h
    ndt = provider_node_dt(spg, st)
    assert ndt.min() == pytest.approx(spg.stable_dt(st), rel=1e-12)  # the SPG part's own bound
    mass = spg.rho * np.zeros(m.n_nodes)
    spg.add_mass(mass)
    target = 3.0 * 0.9 * ndt.min()
    ms = mass_scaling(mass, ndt, target, tssfac=0.9)
    assert ms.total_added == pytest.approx(8.0 * mass.sum())  # uniform spacing: (3)^2 - 1 everywhere

    def run(kwargs):
        from spgfem.spg import SPGPart

        p = m.parts["s"]
        part = SPGPart(m.X, p.node_ids, p.cells, "hexahedron", p.material)
        s = new_state(m.X)
        s.v[:, 0] = 0.01 * np.sin(np.pi * m.X[:, 2] / 0.1)
        sim = Simulation(s, [part], **kwargs)
        sim.run(n_steps=400)
        return sim

    sim = run(ms.simulation_kwargs())
    assert sim.dt == pytest.approx(target)
    assert sim.energies.balance_error() < 1e-9
    assert np.abs(sim.state.v).max() < 0.02
    with pytest.raises(SimulationError):
        run({"dt": target, "allow_unstable_dt": True})


def test_energy_ratio_and_force_difference_checks():
    ie = np.linspace(0, 10.0, 101)
    ke = np.full(101, 0.2)
    r = energy_ratio_check(ke, ie)
    assert r["ke_ie_max"] == pytest.approx(0.2) and r["passed"] is False  # from IE = 1.0 on
    assert energy_ratio_check(ke * 0.1, ie)["passed"]
    ke[60] = 1.5    # 1.5 J over 6 J: above the 0.2 at IE = 1 J
    r = energy_ratio_check(ke, ie)
    assert r["index_of_max"] == 60 and r["ke_ie_max"] == pytest.approx(0.25)
    d = np.linspace(0, 1, 50)
    fd = force_difference(d, 100 * d, d, 105 * d)
    assert fd["peak_diff"] == pytest.approx(0.05) and fd["mean_diff"] == pytest.approx(0.05) and fd["passed"]
    assert not force_difference(d, 100 * d, d, 120 * d)["passed"]
    with pytest.raises(UserError, match="common|share"):
        force_difference(d, d, d + 2, d)


def test_quasi_static_verdict_on_the_punch():
    """The E0 punch without damping: a slow push (2 mm in 0.4 s; c_p = 37 m/s) is quasi-static and
    agrees with a 4× faster one; a push in 0.02 s is not (KE/IE and the mean force differ)."""
    from verification.E0_punch import punch_column

    runs = {T: punch_column(travel_time=T, end_time=T, damping=0.0)["curve"] for T in (0.4, 0.1, 0.02)}
    ok = quasi_static_verdict(runs[0.4][:, 2], runs[0.4][:, 3], first_run=(runs[0.4][:, 0], runs[0.4][:, 1]),
                              second_run=(runs[0.1][:, 0], runs[0.1][:, 1]))
    assert ok["quasi_static"], ok["reasons"]
    bad = quasi_static_verdict(runs[0.02][:, 2], runs[0.02][:, 3], first_run=(runs[0.1][:, 0], runs[0.1][:, 1]),
                               second_run=(runs[0.02][:, 0], runs[0.02][:, 1]))
    assert not bad["quasi_static"] and len(bad["reasons"]) == 2
    alone = quasi_static_verdict(runs[0.4][:, 2], runs[0.4][:, 3])
    assert "not run" in alone["criterion"] and alone["two_speed"] is None


def test_node_dt_out_buffer_is_overwritten():
    """A reused (uninitialised) buffer gives the same result as a fresh array: inf outside the part."""
    X = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [9, 9, 9]], float)
    buf = np.full(4, -7.0)
    d = node_critical_dt(X, [0, 1, 2], 4.0, 1.0, out=buf)
    assert d is buf
    np.testing.assert_allclose(d, [0.5, 0.5, 1.0, np.inf])
