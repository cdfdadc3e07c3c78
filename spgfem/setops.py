"""Set operations on 1-D integer arrays for the time loop: sorted unique values and the union with
a sorted set, by sorting instead of ``np.unique``.

Why not ``np.unique`` / ``np.union1d``: since numpy 2.3 ``np.unique`` without ``return_index``,
``return_inverse`` or ``return_counts`` finds the values with a hash table and sorts them after,
which on this project's int64 pair keys and row ids is 10–40 times slower than a sort (numpy 2.4.6,
2 threads, 2026-12-25: 1 000 000 random int64 keys 0.70 s against 0.016 s for ``np.sort``; 20 000
row ids 3.2 ms against 0.2 ms). ``np.union1d`` calls it on the concatenation. In the blade shear the
set of broken bonds of the soil reaches 4.7 million keys at site I, and merging the newly broken
ones into it at every reference update took 4.1 s of a 5.7 s update (``spgfem bench shear_profile
--site I --checkpoint …`` at the end of the stroke).

The results are the same values, in the same (ascending) order, as ``np.unique`` and
``np.union1d`` give, so replacing them changes no bit of a run.
"""
from __future__ import annotations

import numpy as np


def _drop_repeats(a: np.ndarray) -> np.ndarray:
    """The first of each run of equal values of the sorted 1-D array ``a``."""
    if a.size < 2:
        return a
    keep = np.empty(a.size, dtype=bool)
    keep[0] = True
    np.not_equal(a[1:], a[:-1], out=keep[1:])
    return a[keep]


def unique_sorted(values: np.ndarray) -> np.ndarray:
    """The distinct values of a 1-D array in ascending order (``np.unique(values)``), by a sort and a
    mask of the first of each run of equal values. A new array; ``values`` is not changed."""
    return _drop_repeats(np.sort(np.asarray(values).ravel()))


def union_sorted(sorted_unique: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``np.union1d(sorted_unique, values)`` for a first argument that is already sorted and free of
    repeats (e.g. a set kept across steps) and a second one of any order, usually much smaller: one
    stable sort of the two together (numpy's timsort takes the set as one run, so the cost is about
    linear in its length: 0.04 s for 4.7 million keys and 20 000 new ones), repeats dropped. A new
    array."""
    merged = np.sort(np.concatenate([np.asarray(sorted_unique).ravel(), np.asarray(values).ravel()]), kind="stable")
    return _drop_repeats(merged)
