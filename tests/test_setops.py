"""spgfem.setops: the sort-based set operations give exactly what np.unique / np.union1d give."""
import numpy as np
import pytest

from spgfem.setops import union_sorted, unique_sorted


@pytest.mark.parametrize("n, high", [(0, 5), (1, 5), (2, 1), (1000, 50), (20000, 10**10)])
def test_unique_sorted_is_np_unique(n, high):
    rng = np.random.default_rng(n)
    x = rng.integers(0, high, n)
    before = x.copy()
    got = unique_sorted(x)
    ref = np.unique(x)
    assert got.dtype == ref.dtype and np.array_equal(got, ref)
    assert np.array_equal(x, before)          # the input is not sorted in place


def test_unique_sorted_of_int32_and_2d():
    rng = np.random.default_rng(3)
    x = rng.integers(0, 40, (50, 4)).astype(np.int32)
    got = unique_sorted(x)
    assert got.dtype == np.int32 and np.array_equal(got, np.unique(x))


@pytest.mark.parametrize("na, nb", [(0, 0), (0, 7), (9, 0), (5000, 300), (300, 5000), (1, 1)])
def test_union_sorted_is_np_union1d(na, nb):
    rng = np.random.default_rng(na + 7 * nb)
    a = np.unique(rng.integers(0, 10**12, na))
    b = np.concatenate([rng.integers(0, 10**12, nb), a[: min(na, nb) // 2]])   # some values already in a
    rng.shuffle(b)
    got = union_sorted(a, b)
    ref = np.union1d(a, b)
    assert got.dtype == ref.dtype and np.array_equal(got, ref)
    assert got is not a


def test_union_sorted_keeps_the_set_unchanged():
    a = np.array([2, 5, 9], dtype=np.int64)
    out = union_sorted(a, np.array([5, 5, 1]))
    assert np.array_equal(out, [1, 2, 5, 9]) and np.array_equal(a, [2, 5, 9])
