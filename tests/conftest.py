import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")


@pytest.fixture
def one_thread():
    """Numba on one thread for the test (small meshes: one thread avoids barrier waits on a loaded
    2-core machine; results do not depend on the thread count, see
    test_fem.py::test_thread_count_independence). Use with
    ``pytestmark = pytest.mark.usefixtures("one_thread")``."""
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)
