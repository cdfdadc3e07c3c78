"""The ``shear`` runner: the in-situ blade shear test as a calibration simulation."""
import json

import pytest

from spgfem.calibrate.study import load_study, parse_study
from spgfem.errors import UserError


def study(factors, shear=None, responses=None, stages=("rsm",)):
    return parse_study({
        "study": {"name": "shear", "runner": "shear", "stages": list(stages)},
        "runner": {"shear": shear if shear is not None else {"site": "soil-only", "resolution": "tiny"}},
        "factors": factors,
        "responses": responses or {"max_force_N": {"target": 200.1, "unit": "N"}},
    })


def test_shear_runner_refuses_bad_names_before_any_run():
    with pytest.raises(UserError, match=r"soil.COHX is not a field of the inner-soil card .*did you mean 'COH'"):
        study({"soil.COHX": {"low": 5e4, "high": 1e5}})
    with pytest.raises(UserError, match=r"fhwa_soil.COH = -10000 is outside the allowed range \(0, inf\)"):
        study({"soil.COH": {"low": -1e4, "high": 1e5}})
    with pytest.raises(UserError, match=r"'spead' is not a shear-test field \(did you mean 'speed'\?\)"):
        study({"soil.COH": {"low": 5e4, "high": 1e5}}, shear={"spead": 1.0})
    with pytest.raises(UserError, match=r"'sitee' is not a numeric shear-test field"):
        study({"shear.sitee": {"low": 0.0, "high": 1.0}})
    with pytest.raises(UserError, match=r"takes 'soil.<FIELD>'"):
        study({"card.COH": {"low": 5e4, "high": 1e5}})
    with pytest.raises(UserError, match=r"low = 200000 must be < high = 100000"):
        study({"soil.COH": {"low": 2e5, "high": 1e5}})
    with pytest.raises(UserError, match=r"speed = 0.0 is outside the allowed range"):
        study({"shear.speed": {"low": 0.0, "high": 1.0}})


def test_shear_runner_runs_a_point_and_reads_the_summary(tmp_path):
    s = study({"soil.COH": {"low": 5e4, "high": 1e5}},
              shear={"site": "soil-only", "resolution": "tiny", "speed": 2.0, "stroke": 0.02,
                     "mesh_cache": str(tmp_path / "meshes")},
              responses={"max_force_N": {"target": 200.1}, "mean": {"target": 1.0, "quantity": "results.mean_force_N"}})
    s.runner.out_root = str(tmp_path / "cases")
    out = s.runner({"soil.COH": 7.5e4})
    assert out["max_force_N"] > 0 and 0 < out["mean"] <= out["max_force_N"]
    (summary,) = list((tmp_path / "cases").glob("*/summary.json"))
    data = json.loads(summary.read_text())
    assert data["inputs"]["config"]["soil"] == {"COH": 7.5e4}
    assert data["results"]["max_force_N"] == pytest.approx(out["max_force_N"])
    assert not list((tmp_path / "cases").glob("*/*.vtu"))  # no VTU series per point


def test_soil_only_calibration_example_parses():
    from pathlib import Path

    st = load_study(Path(__file__).resolve().parents[1] / "examples" / "calibration_shear_soil_only.toml")
    assert st.runner.kind == "shear"
    assert {f.name for f in st.factors} == {"soil.COH", "soil.PHIMAX"}


def test_shear_runner_holds_the_case_default_speed_for_every_point():
    """Without a speed in [runner.shear] every point runs at the case's default speed, resolved once
    from the table (a shear.offset factor crossing the stem does not change it), and a default other
    than 0.5 m/s (the default before 2026-12-25) is part of the key, so finished points of another
    speed are not reused."""
    coarse = study({"shear.offset": {"low": 0.0, "high": 0.05}}, shear={"site": "II", "resolution": "coarse"})
    assert coarse.runner.default_speed == 0.25 and "default speed 0.25" in coarse.runner.key
    assert {coarse.runner.config({"shear.offset": v}).speed for v in (0.0, 0.04)} == {0.25}
    default = study({"shear.offset": {"low": 0.0, "high": 0.05}}, shear={"site": "II", "resolution": "default"})
    assert default.runner.config({"shear.offset": 0.0}).speed == 0.5   # the table's plane, not the point's
    assert "default speed" not in default.runner.key
    given = study({"soil.COH": {"low": 5e4, "high": 1e5}}, shear={"site": "I", "speed": 0.5})
    assert given.runner.default_speed is None and given.runner.config({"soil.COH": 6e4}).speed == 0.5
