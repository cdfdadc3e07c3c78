"""Property-based checks (hypothesis): random strain increments never leave a returned stress
outside the yield surface beyond the model's documented tolerance; a rigid rotation of the state
and the increment rotates the result (objectivity)."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import materials
from verification.B5_admissible import _cards, _to_m, _to_v, yield_excess

CARDS = _cards()
TOL = {"fhwa_soil": materials.fhwa.RETURN_TOL * (1 + 1e-6), "mohr_coulomb": 1e-10, "plastic_kinematic": 1e-12,
       "isotropic_plastic": 1e-12}

increments = st.lists(st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=6, max_size=6), min_size=1,
                      max_size=6)
angles = st.tuples(st.floats(0, 2 * math.pi), st.floats(0, math.pi), st.floats(0, 2 * math.pi))


def _setup(label):
    model, valid, params = materials.load_card(CARDS[label])
    G = model.shear_modulus(valid)
    ys = valid.get("COH", valid.get("CVAL", valid.get("SIGY", 1.0))) / (2 * G)
    return model, valid, params, ys


def _euler(a, b, c):
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    rz1 = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cb, -sb], [0, sb, cb]])
    rz2 = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rz1 @ rx @ rz2


@pytest.mark.parametrize("label", list(CARDS))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=increments)
def test_returned_stress_admissible(label, path):
    model, valid, params, ys = _setup(label)
    deps = np.array(path) * ys
    stress = np.zeros((1, 6))
    hist = np.zeros((1, model.n_hist))
    diag = np.zeros((1, 3))
    for d in deps:
        model.kernel(stress, hist, d[None, :].copy(), np.zeros((1, 3)), 1e-3, params, diag)
        if diag[0, 0] >= 1.5:  # reported as not converged: never counted as admissible
            assert materials.count_unconverged(diag) == 1
            continue
        assert yield_excess(model.name, valid, params, stress, hist)[0] <= TOL[model.name]


@pytest.mark.parametrize("label", list(CARDS))
@settings(max_examples=40, deadline=None)
@given(path=increments, rot=angles)
def test_objectivity(label, path, rot):
    model, valid, params, ys = _setup(label)
    Q = _euler(*rot)
    deps = np.array(path) * ys
    sa = np.zeros((1, 6))
    ha = np.zeros((1, model.n_hist))
    sb = np.zeros((1, 6))
    hb = np.zeros((1, model.n_hist))
    d = np.zeros((1, 3))
    for e in deps:
        model.kernel(sa, ha, e[None, :].copy(), np.zeros((1, 3)), 1e-3, params, d)
        eb = _to_v(Q @ _to_m(e) @ Q.T)[None, :]
        model.kernel(sb, hb, eb, np.zeros((1, 3)), 1e-3, params, d)
    expect = _to_v(Q @ _to_m(sa[0]) @ Q.T)
    scale = np.max(np.abs(sa)) + valid.get("COH", valid.get("CVAL", valid.get("SIGY", 1.0)))
    # fhwa_soil's cutting plane stops within RETURN_TOL of the surface: rotated round-off may take
    # one more or one fewer iteration, which moves the stress by at most ~RETURN_TOL·scale
    tol = 1e-9 if model.name != "fhwa_soil" else 10 * materials.fhwa.RETURN_TOL
    assert np.max(np.abs(sb[0] - expect)) <= tol * scale
    assert np.allclose(hb[0, 0], ha[0, 0], rtol=1e-6, atol=1e-12)
