"""verification._shear_runs: a finished run is reused, and its results are recomputed from its
record with the current spgfem.shear.analyse (a run made before a result key existed reports it)."""
import json
import types

import pytest

from spgfem.shear import ShearConfig, ShearRecord, analyse
from verification._shear_runs import _MEMO, shear_run


def test_a_finished_run_is_reused_with_its_results_recomputed(tmp_path):
    cfg = ShearConfig(site="I", resolution="coarse", vtu=False)
    out = tmp_path / "shear" / "I_coarse"
    out.mkdir(parents=True)
    (out / "config.json").write_text(json.dumps(cfg.fingerprint_inputs(), default=str))
    rec = ShearRecord()
    for t, d, f, f_stem in ((0.02, 0.0, 900.0, 900.0), (0.04, 0.012, 800.0, 760.0), (0.06, 0.03, 300.0, 9.0)):
        rec.add(t, t, f, d, 0.1, {"stem": f_stem, "soil": f - f_stem})
    rec.write_csv(out / "force_displacement.csv")
    # a summary written before the stem-dependent keys existed
    (out / "summary.json").write_text(json.dumps({"status": "completed", "results": {"max_force_N": 900.0}}))
    _MEMO.clear()
    try:
        s = shear_run(types.SimpleNamespace(out_dir=tmp_path), "I", "coarse")
    finally:
        _MEMO.clear()
    assert s["out_dir"] == str(out) and s["status"] == "completed"   # reused, not run
    assert s["results"] == analyse(ShearRecord.read_csv(out / "force_displacement.csv"), cfg.tau_min_depth)
    r = s["results"]
    assert r["peak_shear_stress_without_stem_Pa"] == pytest.approx(291.0 / (0.1 * 0.03))
    assert r["peak_shear_stress_after_stem_Pa"] == pytest.approx(300.0 / (0.1 * 0.03))   # 9 N of 300 N: 3 %
    assert r["stem_cut_until_depth_m"] == 0.012
