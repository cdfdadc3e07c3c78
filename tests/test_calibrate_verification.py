"""Verification case F (VERIFICATION.md section F) through the harness."""
import pytest

from verification import harness


@pytest.mark.parametrize("case", ["F1_box_behnken", "F2_plackett_burman"])
def test_case_f(case, tmp_path):
    pytest.importorskip("statsmodels")
    rows = harness.run_case(case, out_dir=tmp_path, quick=True)
    assert rows
    bad = [(r.quantity, r.measured, r.reference, r.note) for r in rows if r.status != "passed"]
    assert not bad, bad
    assert any(p.endswith(".png") for r in rows for p in r.plots)
