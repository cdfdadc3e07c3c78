"""Material kernels, erosion add-on and point driver; verification cases B1–B5 (quick)."""
import math

import numpy as np
import pytest

import materials
from materials import library, point_driver as pd
from materials.erosion import REASONS, erosion_active, erosion_check, erosion_params


@pytest.mark.parametrize("case", ["B1_fhwa_surface", "B2_triaxial", "B3_mohr_coulomb", "B4_plastic",
                                  "B5_admissible"])
def test_verification_case_quick(case, tmp_path):
    from verification.harness import run_case

    rows = run_case(case, out_dir=tmp_path, quick=True)
    bad = [(r.quantity, r.measured, r.reference, r.status, r.note) for r in rows if r.status != "passed"]
    assert rows and not bad, bad
    plots = {p for r in rows for p in r.plots}
    assert all((tmp_path / p.split("/")[-1]).stat().st_size > 10_000 for p in plots)
    if case == "B2_triaxial":  # triaxial plots at 0, 25, 50, 100 kPa for AHYP = 0 and 0.1·c·cotφ
        assert len(plots) == 2


def test_intrmx_one_is_reported():
    """A return that fails to reach the surface in INTRMX iterations is flagged and counted."""
    card = dict(library.load("maize_inner_soil"), INTRMX=1, ECCEN=0.55)
    model, valid, params = materials.load_card(card)
    n = 50
    rng = np.random.default_rng(3)
    deps = rng.normal(0, 0.05, (n, 6))  # ~ 60 yield strains: far outside
    stress = np.zeros((n, 6))
    hist = np.zeros((n, 3))
    diag = np.zeros((n, 3))
    model.kernel(stress, hist, deps, np.zeros((n, 3)), 1.0, params, diag)
    k = materials.count_unconverged(diag)
    assert k > 0
    flagged = diag[:, 0] == 2.0
    assert np.all(diag[flagged, 2] > materials.fhwa.RETURN_TOL)
    # the same increments with the paper's INTRMX = 10 are fewer or none
    params10 = materials.get("fhwa_soil").pack(dict(valid, INTRMX=10))
    s2, h2, d2 = np.zeros((n, 6)), np.zeros((n, 3)), np.zeros((n, 3))
    model.kernel(s2, h2, deps, np.zeros((n, 3)), 1.0, params10, d2)
    assert materials.count_unconverged(d2) < k


def test_fhwa_gammar_zero_exact_and_viscous_overstress():
    base = library.load("maize_inner_soil")
    inv = pd.triaxial(base, 0.0, 0.06, 60, dt=1e-3)
    same = pd.triaxial(dict(base, GAMMAR=0.0, VN=3.0), 0.0, 0.06, 60, dt=1e-3)
    assert np.array_equal(inv.stress, same.stress)
    visc = pd.triaxial(dict(base, GAMMAR=1e-3), 0.0, 0.06, 60, dt=1e-3)
    assert visc.peak_q > 1.05 * inv.peak_q  # Duvaut–Lions overstress at η = Δt


def test_fhwa_hardening_placeholder_and_damage_placeholder():
    base = library.load("maize_inner_soil")
    hard = pd.triaxial(dict(base, AN=0.5, ET=5.0), 50e3, 0.3, 300)
    # starts weaker than φ = PHIMAX and approaches it with plastic strain
    ref = pd.triaxial(base, 50e3, 0.3, 300)
    first = np.argmax(hard.diag[:, 0] > 0)
    phi0, c = 0.5 * base["PHIMAX"], base["COH"]
    q_y0 = (50e3 * math.sin(phi0) + c * math.cos(phi0)) / (1 / math.sqrt(3) - math.sin(phi0) / 3)  # F = 0 at φ₀
    assert hard.q[first - 1] < q_y0 < hard.q[first] and hard.q[first] == pytest.approx(q_y0, rel=0.01)
    assert hard.q[-1] == pytest.approx(ref.q[-1], rel=0.02)
    assert np.all(np.diff(hard.q[first:]) > -1e-6 * ref.peak_q)
    dam = pd.triaxial(dict(base, DINT=0.01, VDFM=20.0, LCHAR=0.01, PHIRES=0.1), 50e3, 0.3, 300)
    D = dam.hist_column("damage")
    assert D[-1] > 0.5 and np.all(np.diff(D) >= 0)
    assert dam.q[-1] < 0.7 * ref.q[-1]


def test_fhwa_apex_hydrostatic_tension():
    base = dict(library.load("maize_inner_soil"), AHYP=5e3)
    deps = np.zeros((20, 6))
    deps[:, :3] = 0.002
    r = pd.strain_path(base, deps)
    p_apex = 5e3 - base["COH"] / math.tan(base["PHIMAX"])
    assert -r.stress[-1, 0] == pytest.approx(p_apex, rel=1e-12)
    assert np.allclose(r.stress[-1, 3:], 0) and np.ptp(r.stress[-1, :3]) == 0


def test_driver_paths_elastic_closed_forms():
    el = dict(model="elastic", RO=1.0, E=10e6, PR=0.25)
    K, G = 10e6 / 1.5, 4e6
    r = pd.constrained(el, 0.01, 10)
    assert r.stress[-1, 2] == pytest.approx(-(K + 4 * G / 3) * 0.01, rel=1e-12)
    r = pd.unconfined(el, 0.01, 10)
    assert r.q[-1] == pytest.approx(10e6 * 0.01, rel=1e-9)
    assert r.strain[-1, 0] == pytest.approx(0.25 * 0.01, rel=1e-7)
    r = pd.simple_shear(el, 0.02, 4)
    assert r.stress[-1, 5] == pytest.approx(G * 0.02, rel=1e-12)
    r = pd.triaxial(el, 1e5, 0.0 + 1e-3, 5)
    assert r.p[0] == pytest.approx(1e5, rel=1e-9) and r.stress[-1, 0] == pytest.approx(-1e5, rel=1e-9)


def test_driver_refuses_rigid_and_bad_input():
    with pytest.raises(materials.MaterialCardError, match="rigid"):
        pd.unconfined(library.load("blade_65Mn"), 0.01, 10)
    with pytest.raises(materials.MaterialCardError, match="n_steps"):
        pd.unconfined(library.load("maize_inner_soil"), 0.01, 0)
    with pytest.raises(materials.MaterialCardError, match="confinement"):
        pd.triaxial(library.load("maize_inner_soil"), -1.0, 0.01, 10)


def test_mc_unconfined_peak_q_for_calibration():
    card = dict(model="mohr_coulomb", RO=1800.0, GMOD=2e6, RNU=0.3, PHI=math.radians(25), CVAL=20e3)
    r = pd.unconfined(card, 0.05, 100)
    assert r.peak_q == pytest.approx(2 * 20e3 * math.cos(math.radians(25)) / (1 - math.sin(math.radians(25))), rel=1e-9)
    assert r.hist_column("eps_p")[-1] > 0


def test_j2_simple_shear_plateau_and_cowper_symonds():
    card = dict(model="plastic_kinematic", RO=1.0, E=280e6, PR=0.3, SIGY=12e6, ETAN=0.0, BETA=1.0)
    r = pd.simple_shear(card, 0.5, 100, dt=1.0)
    assert r.stress[-1, 5] == pytest.approx(12e6 / math.sqrt(3), rel=1e-10)
    # Cowper–Symonds: β_r = 1 + (ε̇/SRC)^(1/SRP), ε̇ = √(2/3 ė:ė) = γ̇/√3 in simple shear
    gamma, n, dt = 0.5, 100, 1e-3
    rate = (gamma / n / dt) / math.sqrt(3)
    rc = pd.simple_shear(dict(card, SRC=40.0, SRP=5.0), gamma, n, dt=dt)
    assert rc.stress[-1, 5] == pytest.approx(12e6 / math.sqrt(3) * (1 + (rate / 40.0) ** 0.2), rel=1e-10)


def test_isotropic_plastic_pressure_from_bulk():
    c = library.load("maize_root_level_2")
    deps = np.zeros((5, 6))
    deps[:, :3] = -1e-3
    r = pd.strain_path(c, deps)
    assert r.p[-1] == pytest.approx(c["BULK"] * 3 * 5e-3, rel=1e-12)
    assert r.hist_column("eps_p")[-1] == 0


def test_jaumann_rotation_of_stressed_point():
    """Pure spin 90° about z in 2000 steps rotates σ_xx into σ_yy (Jaumann, error O(Δθ))."""
    for name in ("maize_inner_soil", "maize_stem"):
        card = library.load(name)
        n = 2000
        deps = np.zeros((n + 1, 6))
        spin = np.zeros((n + 1, 3))
        deps[0, 0] = -1e-3  # prestress
        spin[1:, 0] = 0.5 * math.pi / n  # Ω_xy
        r = pd.strain_path(card, deps, dspin=spin)
        s0 = r.stress[1]
        s1 = r.stress[-1]
        assert s1[1] == pytest.approx(s0[0], rel=2e-3)
        assert s1[0] == pytest.approx(s0[1], rel=2e-3)


def test_sym_eig3_matches_numpy():
    from materials._tensor import from_principal, sym_eig3

    rng = np.random.default_rng(5)
    for k in range(300):
        v = rng.normal(size=6)
        if k % 3 == 0:
            v[3:] = 0.0
            v[1] = v[0]  # repeated eigenvalue
        m = np.array([[v[0], v[3], v[5]], [v[3], v[1], v[4]], [v[5], v[4], v[2]]])
        e = sym_eig3(*v)
        assert np.allclose(e[:3], np.sort(np.linalg.eigvalsh(m))[::-1], atol=1e-13)
        assert np.allclose(from_principal(e[0], e[1], e[2], e), v, atol=1e-13)


def test_rigid_kernel_zero_stress():
    m, v, p = materials.load_card(library.load("blade_65Mn"))
    s = np.ones((3, 6))
    m.kernel(s, np.zeros((3, 0)), np.ones((3, 6)), np.zeros((3, 3)), 1.0, p, np.zeros((3, 3)))
    assert not s.any()
    assert m.shear_modulus(v) == pytest.approx(1.96e11 / 2.6)


def test_erosion_criteria_and_irreversibility():
    card = dict(library.load("maize_root_level_1"), erosion={"FAIL": 0.1, "MXEPS": 0.3, "DTMIN": 1e-8})
    card = materials.get("isotropic_plastic").validate(card)
    p = erosion_params(card)
    assert erosion_active(p)
    n = 5
    stress = np.zeros((n, 6))
    hist = np.zeros((n, 1))
    strain = np.zeros((n, 6))
    dt = np.full(n, 1e-6)
    hist[1, 0] = 0.2           # FAIL
    strain[2, 5] = 0.35        # principal strain 0.35 (pure shear ε_zx)
    dt[3] = 1e-9               # DTMIN
    flags = np.zeros(n, np.int64)
    assert erosion_check(stress, hist, strain, dt, p, flags) == 3
    assert list(flags) == [0, 1, 2, 9, 0]
    assert REASONS[2].startswith("MXEPS")
    hist[1, 0] = 0.0
    assert erosion_check(stress, hist, strain, dt, p, flags) == 0  # stays eroded, not recounted
    assert flags[1] == 1
    assert not erosion_active(erosion_params(library.load("maize_root_level_1")))


def test_erosion_strain_bound_skips_only_points_that_cannot_erode():
    """The principal-strain criteria compute eigenvalues only where m ± √(2/3 e:e) reaches
    MXEPS/MNEPS: the flags equal a brute force over numpy's eigenvalues, for strains spread around
    both thresholds (principal strains near ±0.3, shear-dominated and near-hydrostatic)."""
    card = dict(model="elastic", RO=1.0, K=1.0, G=1.0, erosion={"MXEPS": 0.3, "MNEPS": -0.3})
    p = erosion_params(materials.get("elastic").validate(card))
    rng = np.random.default_rng(7)
    n = 20000
    strain = rng.normal(0.0, 0.12, (n, 6))
    strain[: n // 4, :3] = rng.normal(0.0, 0.2, (n // 4, 1))        # near-hydrostatic
    strain[n // 4: n // 2, :3] = 0.0                                # pure shear
    flags = np.zeros(n, np.int64)
    erosion_check(np.zeros((n, 6)), np.zeros((n, 1)), strain, np.array([np.inf]), p, flags)
    T = np.empty((n, 3, 3))
    T[:, 0, 0], T[:, 1, 1], T[:, 2, 2] = strain[:, 0], strain[:, 1], strain[:, 2]
    T[:, 0, 1] = T[:, 1, 0] = strain[:, 3]
    T[:, 1, 2] = T[:, 2, 1] = strain[:, 4]
    T[:, 2, 0] = T[:, 0, 2] = strain[:, 5]
    ev = np.linalg.eigvalsh(T)
    expect = np.where(ev[:, 2] >= 0.3, 2, np.where(ev[:, 0] <= -0.3, 3, 0))
    near = (np.abs(ev[:, 2] - 0.3) < 1e-12) | (np.abs(ev[:, 0] + 0.3) < 1e-12)
    assert 0.2 * n < np.count_nonzero(expect) < 0.8 * n
    assert np.array_equal(flags[~near], expect[~near])


def test_erosion_model_limits_folded_in():
    stem = materials.get("plastic_kinematic").validate(dict(library.load("maize_stem"), FS=0.4))
    p = erosion_params(stem)
    flags = np.zeros(2, np.int64)
    hist = np.zeros((2, 7))
    hist[0, 0] = 0.41
    assert erosion_check(np.zeros((2, 6)), hist, np.zeros((2, 6)), np.array([np.inf]), p, flags) == 1
    assert flags[0] == 1
    soil = materials.get("fhwa_soil").validate(dict(library.load("maize_inner_soil"), DINT=0.01, VDFM=10.0,
                                                    LCHAR=0.01, DAMLEV=0.9, EPSMAX=0.2))
    p = erosion_params(soil)
    hist = np.zeros((3, 3))
    hist[0, 2] = 0.95
    strain = np.zeros((3, 6))
    strain[1, 0] = 0.25
    flags = np.zeros(3, np.int64)
    assert erosion_check(np.zeros((3, 6)), hist, strain, np.array([np.inf]), p, flags) == 2
    assert list(flags) == [10, 2, 0]
    with pytest.raises(materials.MaterialCardError, match="FAIL needs an effective plastic strain"):
        erosion_params(dict(model="elastic", RO=1.0, K=1.0, G=1.0, erosion={"FAIL": 0.1}))


def test_mc_tension_cutoff_corners_and_tresca():
    base = dict(model="mohr_coulomb", RO=1.0, GMOD=1e6, RNU=0.3, PHI=math.radians(30), CVAL=1e4)
    deps = np.zeros((10, 6))
    deps[:, :3] = 1e-3
    r = pd.strain_path(dict(base, TCUT=2e3), deps)  # hydrostatic tension: cut-off apex σ = TCUT·1
    assert np.allclose(r.stress[-1, :3], 2e3, rtol=1e-12) and np.allclose(r.stress[-1, 3:], 0)
    r = pd.uniaxial(dict(base, TCUT=0.0), np.linspace(0, 0.01, 11)[1:])
    assert abs(r.stress[-1, 2]) < 1e-6
    deps = np.zeros((10, 6))
    deps[:, 0] = deps[:, 1] = 2e-3  # biaxial tension with axial compression: cut-off edge + MC plane
    deps[:, 2] = -4e-3
    r = pd.strain_path(dict(base, TCUT=2e3), deps)
    s = np.sort(r.stress[-1, :3])[::-1]
    sp = math.sin(math.radians(30))
    assert s[0] == pytest.approx(2e3) and s[1] == pytest.approx(2e3)
    assert (s[0] - s[2]) + (s[0] + s[2]) * sp - 2e4 * math.cos(math.radians(30)) == pytest.approx(0, abs=1e-6)
    tresca = dict(base, PHI=0.0)
    assert pd.unconfined(tresca, 0.05, 50).peak_q == pytest.approx(2e4, rel=1e-10)
    assert math.isinf(materials.get("mohr_coulomb").validate(tresca)["TCUT"])


def test_back_stress_rotates_with_spin():
    """Kinematic hardening: after a 90° spin about z the back stress α_xx has moved to α_yy."""
    from materials.elastic import jaumann_rotate, jaumann_rotate_cols

    card = dict(library.load("maize_stem"), ETAN=28e6, BETA=0.0)
    n = 8000  # explicit Jaumann steps: the amplitude error is O(n·Δθ²) = 3e-4 here
    deps = np.zeros((n + 10, 6))
    spin = np.zeros((n + 10, 3))
    deps[:10, 0] = 1e-2  # plastic stretch along x (uniaxial strain, enough to yield)
    deps[:10, 1] = deps[:10, 2] = -5e-3
    spin[10:, 0] = 0.5 * math.pi / n
    r = pd.strain_path(card, deps, dspin=spin)
    a0 = r.hist[10, 1:7]
    a1 = r.hist[-1, 1:7]
    assert abs(a0[0]) > 1e5
    assert a1[1] == pytest.approx(a0[0], rel=2e-3) and a1[0] == pytest.approx(a0[1], rel=2e-3)
    # the column variant equals the stress rotation
    x = np.random.default_rng(1).normal(size=(1, 7))
    w = np.array([[0.01, -0.02, 0.03]])
    y = x[:, 1:].copy()
    jaumann_rotate(y, 0, w)
    jaumann_rotate_cols(x, 0, 1, w)
    assert np.allclose(x[:, 1:], y, rtol=0, atol=1e-15)
