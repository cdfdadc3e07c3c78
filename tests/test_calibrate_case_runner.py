"""The ``case:PATH`` runner: factors written into a simulation case file by dotted names."""
import math
from pathlib import Path

import pytest

from spgfem.calibrate.study import parse_study
from spgfem.errors import UserError

ROOT = Path(__file__).resolve().parents[1]

CASE = """
[case]
name = "tiny_block"
[mesh]
box = { size = [0.1, 0.1, 0.1], divisions = [2, 2, 2], cell_type = "hexahedron" }
[materials.soil]
model = "elastic"
RO = 1800.0
E = 5.0e6
PR = 0.3
[parts.block]
kind = "spg"
material = "soil"
[[boundary]]
type = "fixed"
set = "zmin"
[[boundary]]
type = "velocity"
set = "zmax"
components = ["z"]
velocity = [-0.05]
rise_time = 0.0005
[run]
end_time = 0.001
[output]
dir = "unused"
"""


def study(tmp_path, factors, responses=None):
    (tmp_path / "block.toml").write_text(CASE)
    return parse_study({
        "study": {"name": "case", "runner": "case:block.toml", "stages": ["rsm"]},
        "factors": factors,
        "responses": responses or {"internal": {"goal": "maximize", "quantity": "energies.internal"}},
    }, source=tmp_path / "study.toml")


def test_case_runner_field_errors(tmp_path):
    with pytest.raises(UserError, match=r"run has no field 'end_tme' \(did you mean 'end_time'\?\)"):
        study(tmp_path, {"run.end_tme": {"low": 1e-3, "high": 2e-3}})
    with pytest.raises(UserError, match=r"unknown card field 'EE'; did you mean 'E'"):
        study(tmp_path, {"materials.soil.EE": {"low": 4e6, "high": 6e6}})
    with pytest.raises(UserError, match=r"index 5 is outside boundary"):
        study(tmp_path, {"boundary.5.velocity.0": {"low": -0.1, "high": -0.01}})
    with pytest.raises(UserError, match=r"PR"):
        study(tmp_path, {"materials.soil.PR": {"low": 0.3, "high": 0.6}})  # ν ≥ 0.5 at a corner
    with pytest.raises(UserError, match=r"response 'internal': 'test' is not used by the case runner"):
        study(tmp_path, {"materials.soil.E": {"low": 4e6, "high": 6e6}},
              {"internal": {"goal": "maximize", "test": "unconfined"}})


def test_case_runner_runs_points(tmp_path):
    pytest.importorskip("spgfem.spg")
    from spgfem.calibrate.run import run_points

    s = study(tmp_path, {"materials.soil.E": {"low": 4e6, "high": 6e6}})
    s.runner.out_root = str(tmp_path / "cases")
    pts = [{"materials.soil.E": e} for e in (4e6, 6e6)]
    recs = run_points(pts, s.runner, ["internal"], tmp_path / "t.jsonl", scheduler="serial", progress=False)
    assert [r["status"] for r in recs] == ["ok", "ok"], [r["error"] for r in recs]
    e4, e6 = (r["responses"]["internal"] for r in recs)
    assert math.isfinite(e4) and math.isfinite(e6) and e4 > 0 and e6 > 0 and e4 != e6
    assert len(list((tmp_path / "cases").glob("*/summary.json"))) == 2
    # a response path that is not in the summary is a failed point naming the closest key
    s2 = study(tmp_path, {"materials.soil.E": {"low": 4e6, "high": 6e6}},
               {"x": {"goal": "maximize", "quantity": "energies.internl"}})
    s2.runner.out_root = str(tmp_path / "cases2")
    r = run_points(pts[:1], s2.runner, ["x"], tmp_path / "t2.jsonl", scheduler="serial", progress=False)[0]
    assert r["status"] == "failed" and "did you mean 'internal'" in r["error"]
