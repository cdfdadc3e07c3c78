"""``limited_threads(n)``: run a block with at most n numba threads, restoring the setting after.

Small verification models (a few thousand elements) spend most of a parallel kernel call in the
thread barrier; on a shared, loaded machine that costs 10–35× (measured at load ≈ 9 on 2 cores:
verification C1 0.8 s on one thread vs 12.8 s on two, C2 full 7 s vs 248 s). Results do not depend on the thread count (tests/test_fem.py).
"""
from __future__ import annotations

from contextlib import contextmanager


@contextmanager
def limited_threads(n: int = 1):
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), old)))
    try:
        yield
    finally:
        numba.set_num_threads(old)
