"""Designs of spgfem.calibrate.design against textbook designs."""
import itertools

import numpy as np
import pytest

from spgfem.calibrate import design as D
from spgfem.errors import UserError


def rows_set(m):
    return sorted(map(tuple, np.round(np.asarray(m, float), 9).tolist()))


@pytest.mark.parametrize("n", [8, 12, 16, 20, 24])
def test_plackett_burman_orthogonal_and_balanced(n):
    for method in ("pydoe3", "cyclic"):
        m = D.plackett_burman(n - 1, n, method)
        assert m.shape == (n, n - 1)
        assert set(np.unique(m)) == {-1.0, 1.0}
        np.testing.assert_array_equal(m.T @ m, n * np.eye(n - 1))
        np.testing.assert_array_equal(m.sum(axis=0), 0)


def test_plackett_burman_12_textbook_first_row():
    # Plackett & Burman (1946) N = 12 generator: + + − + + + − − − + −
    m = D.pb_cyclic(12)
    assert "".join("+" if v > 0 else "-" for v in m[0]) == "++-+++---+-"
    assert "".join("+" if v > 0 else "-" for v in m[1]) == "-++-+++---+"
    assert np.all(m[-1] == -1)


def test_plackett_burman_default_runs_and_errors():
    assert D.plackett_burman(9).shape == (12, 9)
    assert D.plackett_burman(7).shape == (8, 7)
    assert D.plackett_burman(8).shape == (12, 8)
    with pytest.raises(UserError, match="multiple of 4"):
        D.plackett_burman(5, 10)
    with pytest.raises(UserError, match="> number of factors"):
        D.plackett_burman(8, 8)


def bb_textbook(k, blocks):
    """Box & Behnken (1960): 2^m factorial on each block of factors, others at 0."""
    out = []
    for blk in blocks:
        for signs in itertools.product((-1, 1), repeat=len(blk)):
            r = [0] * k
            for f, s in zip(blk, signs):
                r[f] = s
            out.append(r)
    return out


@pytest.mark.parametrize("k", [3, 4, 5])
def test_box_behnken_pairs(k):
    m = D.box_behnken(k)
    assert rows_set(m) == rows_set(bb_textbook(k, list(itertools.combinations(range(k), 2))))
    assert m.shape[0] == {3: 12, 4: 24, 5: 40}[k]


def test_box_behnken_6_7_are_textbook_not_all_pairs():
    m6 = D.box_behnken(6)
    m7 = D.box_behnken(7)
    assert m6.shape == (48, 6) and m7.shape == (56, 7)  # pyDOE3 would give 60 and 84
    assert np.all((m6 != 0).sum(1) == 3) and np.all((m7 != 0).sum(1) == 3)
    # every factor appears in the same number of runs, and the columns are orthogonal
    for m in (m6, m7):
        nz = (m != 0).sum(0)
        assert len(set(nz)) == 1
        g = m.T @ m
        np.testing.assert_array_equal(g - np.diag(np.diag(g)), 0)
    # k = 7: each pair of factors is varied together in exactly one block (8 runs)
    pairs = ((m7[:, :, None] != 0) & (m7[:, None, :] != 0)).sum(0)
    np.testing.assert_array_equal(pairs[~np.eye(7, dtype=bool)], 8)
    with pytest.raises(UserError, match="number of factors = 2"):
        D.box_behnken(2)
    with pytest.raises(UserError, match="number of factors = 8"):
        D.box_behnken(8)


def test_central_composite_textbook():
    m, a = D.central_composite(2, "rotatable")
    assert a == pytest.approx(np.sqrt(2.0), abs=1e-12)
    textbook = [(-1, -1), (-1, 1), (1, -1), (1, 1), (-a, 0), (a, 0), (0, -a), (0, a)]
    assert rows_set(m) == rows_set(textbook)
    m3, a3 = D.central_composite(3, "rotatable")
    assert a3 == pytest.approx(8 ** 0.25) and m3.shape == (14, 3)
    mf, af = D.central_composite(3, "face")
    assert af == 1.0 and np.abs(mf).max() == 1.0
    mn, an = D.central_composite(2, 1.5)
    assert an == 1.5 and np.abs(mn).max() == 1.5


def test_fractional_factorial_textbook():
    # 2^(7-4)_III with D = AB, E = AC, F = BC, G = ABC (Montgomery Table 8.19)
    m = D.fractional("a b c ab ac bc abc", 7)
    a, b, c = m[:, 0], m[:, 1], m[:, 2]
    np.testing.assert_array_equal(m[:, 3], a * b)
    np.testing.assert_array_equal(m[:, 6], a * b * c)
    assert rows_set(m[:, :3]) == rows_set(list(itertools.product((-1, 1), repeat=3)))


def test_full_factorial_levels():
    m = D.full_factorial([2, 3])
    assert rows_set(m) == rows_set([(i, j) for i in (-1, 1) for j in (-1, 0, 1)])


def test_latin_hypercube_strata_and_seed():
    m = D.latin_hypercube(3, 10, seed=4)
    u = (m + 1) / 2
    for j in range(3):
        np.testing.assert_array_equal(np.sort(np.floor(u[:, j] * 10)), np.arange(10))
    np.testing.assert_array_equal(m, D.latin_hypercube(3, 10, seed=4))


def test_coding_and_design_object():
    f = [D.Factor("card.CVAL", 5e3, 15e3, "Pa"), D.Factor("card.PHI", 0.4, 0.6, "rad")]
    x = np.array([[-1, 1], [0, 0], [0.5, -0.5]])
    a = D.to_actual(x, f)
    np.testing.assert_allclose(a, [[5e3, 0.6], [1e4, 0.5], [12.5e3, 0.45]])
    np.testing.assert_allclose(D.to_coded(a, f), x)
    d = D.make_design("central_composite", f, centre=3, seed=7)
    assert d.n_runs == 11 and d.centre.sum() == 3
    assert sorted(d.run_order) == list(range(11))
    d2 = D.make_design("central_composite", f, centre=3, seed=7)
    np.testing.assert_array_equal(d.run_order, d2.run_order)
    pts = d.points()
    assert set(pts[0]) == {"card.CVAL", "card.PHI"}


def test_factor_and_design_errors():
    with pytest.raises(UserError, match="low = 2 must be < high = 1"):
        D.Factor("card.CVAL", 2.0, 1.0)
    with pytest.raises(UserError, match="low = 1 must be < high = 1"):
        D.Factor("card.CVAL", 1.0, 1.0)
    with pytest.raises(UserError, match="did you mean 'box_behnken'"):
        D.make_design("box_benkhen", [D.Factor("a", 0, 1)] * 3)
