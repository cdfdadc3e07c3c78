"""The SPG verification cases A1–A6 (quick variants) pass at the tolerances of VERIFICATION.md."""
from __future__ import annotations

import pytest

from verification import harness


@pytest.mark.slow
@pytest.mark.parametrize("case", ["A1_reproducing", "A2_patch", "A3_spurious_modes", "A4_pwave",
                                  "A5_cantilever", "A5_cantilever_update_interval", "A6_stable_dt"])
def test_spg_case_passes(case, tmp_path):
    rows = harness.run_case(case, out_dir=tmp_path, quick=True)
    assert rows
    bad = [(r.quantity, r.status, r.measured, r.reference, r.note) for r in rows if r.status != "passed"]
    assert not bad, bad
