"""spgfem.calibrate.rsm against statsmodels (independent) and closed-form cases."""
import numpy as np
import pytest

from spgfem.calibrate import design as D
from spgfem.calibrate import rsm
from spgfem.errors import UserError

sm = pytest.importorskip("statsmodels.api")
smf = pytest.importorskip("statsmodels.formula.api")
pd = pytest.importorskip("pandas")


def _ccd_data(seed=3, noise=0.3, reps=2):
    rng = np.random.default_rng(seed)
    m, _ = D.central_composite(2, "rotatable")
    x = np.vstack([m, np.zeros((reps + 3, 2)), m[:4]])  # replicated corners: pure error
    y = 10 + 2 * x[:, 0] - 3 * x[:, 1] + 1.5 * x[:, 0] * x[:, 1] - 2 * x[:, 0] ** 2 + rng.normal(0, noise, len(x))
    return x, y


def test_quadratic_fit_matches_statsmodels():
    x, y = _ccd_data()
    f = rsm.fit(x, y, "quadratic", ["A", "B"])
    d = pd.DataFrame({"a": x[:, 0], "b": x[:, 1], "y": y})
    m = smf.ols("y ~ a + b + a:b + I(a**2) + I(b**2)", d).fit()
    np.testing.assert_allclose(f.coef, m.params.values, rtol=1e-10)
    np.testing.assert_allclose(f.se, m.bse.values, rtol=1e-10)
    np.testing.assert_allclose(f.p, m.pvalues.values, rtol=1e-8)
    a3 = sm.stats.anova_lm(m, typ=3)
    A = f.anova_dict()
    for ours, theirs in (("A", "a"), ("B", "b"), ("A*B", "a:b"), ("A^2", "I(a ** 2)"), ("B^2", "I(b ** 2)")):
        assert A[ours].ss == pytest.approx(a3.loc[theirs, "sum_sq"], rel=1e-10)
        assert A[ours].p == pytest.approx(a3.loc[theirs, "PR(>F)"], rel=1e-8)
    assert A["Model"].f == pytest.approx(m.fvalue, rel=1e-10)
    assert f.r2 == pytest.approx(m.rsquared, rel=1e-12)
    assert f.r2_adj == pytest.approx(m.rsquared_adj, rel=1e-12)
    assert f.r2_pred == pytest.approx(1 - m.get_influence().ess_press / m.centered_tss, rel=1e-10)
    # lack of fit: against the one-way model on distinct points
    d["pt"] = [f"{u:.6f}_{v:.6f}" for u, v in x]
    sat = smf.ols("y ~ C(pt)", d).fit()
    lof = sm.stats.anova_lm(m, sat)
    assert A["Pure error"].ss == pytest.approx(sat.ssr, rel=1e-10)
    assert A["Lack of fit"].f == pytest.approx(lof["F"].iloc[1], rel=1e-8)
    assert A["Lack of fit"].p == pytest.approx(lof["Pr(>F)"].iloc[1], rel=1e-8)


def test_exact_polynomial_recovered_and_prediction():
    m = D.box_behnken(3)
    x = np.vstack([m, np.zeros((3, 3))])
    coef = dict(zip(["1", "A", "B", "C", "AB", "AC", "BC", "A2", "B2", "C2"],
                    [1.0, 0.5, -2.0, 0.25, 0.75, 0.0, -1.0, 0.3, -0.4, 0.9]))
    X = rsm.model_matrix(x, rsm.model_terms("quadratic", 3))
    y = X @ np.array(list(coef.values()))
    f = rsm.fit(x, y)
    np.testing.assert_allclose(f.coef, list(coef.values()), atol=1e-12)
    z = np.array([[0.3, -0.2, 0.9]])
    assert f.predict(z)[0] == pytest.approx((rsm.model_matrix(z, f.terms) @ np.array(list(coef.values())))[0])


def test_aliased_terms_refused():
    x = D.plackett_burman(3, 4)  # 4 runs: C = ±A·B
    x = np.vstack([x, x])
    with pytest.raises(UserError, match="aliased"):
        rsm.fit(x, np.arange(8.0), ["A", "B", "C", "A*B"])


def test_backward_elimination_drops_null_terms():
    rng = np.random.default_rng(0)
    m = D.box_behnken(3)
    x = np.vstack([m, m, np.zeros((3, 3))])
    y = 5 + 2 * x[:, 0] + 1.0 * x[:, 2] ** 2 + rng.normal(0, 0.05, len(x))
    f, removed = rsm.backward_eliminate(x, y, alpha=0.05)
    assert set(f.term_names) == {"Intercept", "A", "C", "C^2"}  # C kept for hierarchy
    assert "B" in removed
    f2, _ = rsm.backward_eliminate(x, y, alpha=0.05, hierarchy=False)
    assert set(f2.term_names) == {"Intercept", "A", "C^2"}


def test_main_effects_orthogonal_pb():
    x = D.plackett_burman(5, 8, "cyclic")
    y = 3 + 1.5 * x[:, 0] - 0.5 * x[:, 3] + 0.01 * np.arange(8)
    eff = rsm.main_effects(np.vstack([x, np.zeros((2, 5))]), np.r_[y, 3.0, 3.0], list("abcde"))
    by = {e.factor: e for e in eff}
    for j, nm in enumerate("abcde"):
        diff = y[x[:, j] > 0].mean() - y[x[:, j] < 0].mean()
        assert by[nm].effect == pytest.approx(diff, abs=1e-12)
        assert by[nm].ss == pytest.approx(8 * diff ** 2 / 4, rel=1e-10, abs=1e-14)
    assert [e.factor for e in eff[:2]] == ["a", "d"]


def test_steepest_path_direction_and_step():
    x = D.full_factorial([2, 2])
    y = 1 + 2.0 * x[:, 0] - 1.0 * x[:, 1]
    f = rsm.fit(x, y, "linear")
    p = rsm.steepest_path(f, 3, step=0.5)
    np.testing.assert_allclose(p, [[0, 0], [0.5, -0.25], [1.0, -0.5], [1.5, -0.75]])
    np.testing.assert_allclose(rsm.steepest_path(f, 1, direction=-1)[1], [-1.0, 0.5])


def test_desirability_and_optimise_two_targets():
    # responses linear in coded x: y1 = 10 + 2a + b, y2 = 5 − a + 3b; targets at a = 0.4, b = −0.3
    m, _ = D.central_composite(2, "face")
    x = np.vstack([m, np.zeros((1, 2))])
    y1 = 10 + 2 * x[:, 0] + x[:, 1]
    y2 = 5 - x[:, 0] + 3 * x[:, 1]
    fits = {"y1": rsm.fit(x, y1, "linear"), "y2": rsm.fit(x, y2, "linear")}
    goals = [rsm.default_limits(rsm.Goal("y1", target=10 + 0.8 - 0.3), y1),
             rsm.default_limits(rsm.Goal("y2", target=5 - 0.4 - 0.9), y2)]
    opt = rsm.optimise(fits, goals, 2, restarts=8, seed=1)
    assert opt[0].desirability == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(opt[0].coded, [0.4, -0.3], atol=1e-4)
    assert len(opt) == 1  # a unique intersection: one distinct optimum
    g = rsm.Goal("y", target=2.0, low=1.0, high=4.0)
    np.testing.assert_allclose(g.desirability(np.array([0.5, 1.5, 2.0, 3.0, 5.0])), [0, 0.5, 1, 0.5, 0])
    with pytest.raises(UserError, match="target = 5 must lie"):
        rsm.Goal("y", target=5.0, low=1.0, high=4.0)


def test_ascent_box_reproduces_wheat_table6_to_table7():
    # wheat root paper Table 6 (path G, K, R_b and relative errors %) → Table 7 BBD levels
    path = np.array([[6, 2, 0.25], [7, 4, 0.30], [8, 6, 0.35], [9, 8, 0.40], [10, 10, 0.45]])
    err = np.array([49.73, 9.73, 21.08, 41.81, 96.49])
    i, j, lo, hi = rsm.ascent_box(path, err)
    assert (i, j) == (1, 2)
    np.testing.assert_allclose(lo, [7, 4, 0.30])
    np.testing.assert_allclose(hi, [8, 6, 0.35])
