"""Study files, runners and execution errors (serial execution; the Dask paths are in test_calibrate_dask)."""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from spgfem.calibrate.run import ResultsTable, run_points
from spgfem.calibrate.runners import PythonRunner
from spgfem.calibrate.study import load_study, parse_study
from spgfem.errors import UserError

ROOT = Path(__file__).resolve().parents[1]
ANALYTIC = "python:spgfem.calibrate.analytic:mohr_coulomb_strength"


def base(**over):
    d = {
        "study": {"name": "t", "runner": ANALYTIC, "stages": ["rsm", "optimise", "verify"]},
        "factors": {"card.CVAL": {"low": 5e3, "high": 2e4}, "card.PHI": {"low": 0.35, "high": 0.7}},
        "responses": {"ucs": {"target": 34641.016151377546}, "q_100kPa": {"target": 234641.01615137754}},
    }
    for k, v in over.items():
        d[k] = v
    return d


def test_parse_valid_study():
    s = parse_study(base())
    assert [f.name for f in s.factors] == ["card.CVAL", "card.PHI"]
    assert s.response_names == ["ucs", "q_100kPa"]


def test_unknown_parameter_of_python_runner_names_closest():
    d = base()
    d["factors"]["card.PHII"] = d["factors"].pop("card.PHI")
    with pytest.raises(UserError, match=r"'card\.PHII'.*did you mean 'card\.PHI'"):
        parse_study(d)


def test_unknown_card_field_material_point():
    pytest.importorskip("materials.point_driver")
    import materials

    if "mohr_coulomb" not in materials.names():
        pytest.skip("mohr_coulomb not registered in this tree")
    d = base()
    d["study"]["runner"] = "material_point"
    d["runner"] = {"card": {"model": "mohr_coulomb", "RO": 1800.0, "GMOD": 5e6, "RNU": 0.3, "PHI": 0.5,
                            "CVAL": 1e4, "PSI": 0.0}}
    d["factors"] = {"card.CVALL": {"low": 5e3, "high": 2e4}}
    d["responses"] = {"ucs": {"target": 3e4}}
    with pytest.raises(UserError, match=r"card\.CVALL.*unknown card field 'CVALL'; did you mean 'CVAL'"):
        parse_study(d)
    # a range outside the card's allowed range is caught at the box corners
    d["factors"] = {"card.PHI": {"low": 0.5, "high": 1.7}}
    with pytest.raises(UserError, match=r"card\.PHI.*PHI"):
        parse_study(d)
    # an unknown driver argument
    d["factors"] = {"card.CVAL": {"low": 5e3, "high": 2e4}}
    d["responses"] = {"ucs": {"target": 3e4, "args": {"axial_strian": 0.01}}}
    with pytest.raises(UserError, match="did you mean 'axial_strain'"):
        parse_study(d)


@pytest.mark.parametrize("lo,hi", [(2e4, 5e3), (5e3, 5e3)])
def test_factor_low_not_below_high(lo, hi):
    d = base()
    d["factors"]["card.CVAL"] = {"low": lo, "high": hi}
    with pytest.raises(UserError, match=r"factors\.'card\.CVAL': low = .* must be < high"):
        parse_study(d)


def test_unknown_keys_and_stages():
    with pytest.raises(UserError, match=r"\[rsm\]: unknown key 'desing' \(did you mean 'design'\?\)"):
        parse_study(base(rsm={"desing": "box_behnken"}))
    d = base()
    d["study"]["stages"] = ["rsm", "optimize"]
    with pytest.raises(UserError, match="did you mean 'optimise'"):
        parse_study(d)
    d = base()
    d["study"]["runner"] = "case:no/such/case.toml"
    with pytest.raises(UserError, match="case file 'no/such/case.toml' not found"):
        parse_study(d)
    d["study"]["runner"] = "python:spgfem.calibrate.analytic:mohr_coulomb_strenght"
    with pytest.raises(UserError, match="did you mean 'mohr_coulomb_strength'"):
        parse_study(d)
    d = base()
    d["responses"]["ucs"] = {"target": 1.0, "tolerance": 0.0}
    with pytest.raises(UserError, match=r"responses\.ucs\.tolerance = 0 is outside"):
        parse_study(d)


def test_scheduler_that_does_not_answer(tmp_path):
    r = PythonRunner(ANALYTIC, {"ucs": {}})
    with pytest.raises(UserError, match=r"scheduler 'tcp://127\.0\.0\.1:1' did not answer"):
        run_points([{"card.CVAL": 1e4, "card.PHI": 0.5}], r, ["ucs"], tmp_path / "t.jsonl",
                   scheduler="tcp://127.0.0.1:1", progress=False)


def test_cli_bad_study_exit_2(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[study]\nname = "x"\nrunner = "python:spgfem.calibrate.analytic:mohr_coulomb_strength"\n'
                 '[factors."card.CVAL"]\nlow = 2.0\nhigh = 1.0\n[responses.ucs]\ntarget = 1.0\n')
    r = subprocess.run([sys.executable, "-m", "spgfem.cli", "calibrate", str(p)], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0
    assert "low = 2 must be < high = 1" in r.stderr


def failing_model(values):
    """Fails for φ > 0.6 rad (a stand-in for a simulation that diverges)."""
    if values["card.PHI"] > 0.6:
        raise RuntimeError(f"diverged at PHI = {values['card.PHI']}")
    from spgfem.calibrate.analytic import mohr_coulomb_strength

    return mohr_coulomb_strength(values)


def test_failures_recorded_and_study_continues(tmp_path):
    pts = [{"card.CVAL": 1e4, "card.PHI": p} for p in (0.4, 0.5, 0.65, 0.55, 0.7)]
    r = PythonRunner(f"python:{__name__}:failing_model", {"ucs": {}})
    recs = run_points(pts, r, ["ucs"], tmp_path / "t.jsonl", scheduler="serial", progress=False)
    assert [x["status"] for x in recs] == ["ok", "ok", "failed", "ok", "failed"]
    assert "diverged at PHI = 0.65" in recs[2]["error"]
    tab = ResultsTable(tmp_path / "t.jsonl").load()
    assert len(tab) == 5
    # failed points are kept (not rerun) unless asked
    recs2 = run_points(pts, r, ["ucs"], tmp_path / "t.jsonl", scheduler="serial", progress=False)
    assert len((tmp_path / "t.jsonl").read_text().splitlines()) == 5
    run_points(pts, r, ["ucs"], tmp_path / "t.jsonl", scheduler="serial", progress=False, retry_failed=True)
    assert len((tmp_path / "t.jsonl").read_text().splitlines()) == 7
    assert recs2[0]["responses"]["ucs"] == pytest.approx(2e4 * math.cos(0.4) / (1 - math.sin(0.4)), rel=1e-14)


def test_serial_study_recovers_c_phi_and_report(tmp_path):
    p = tmp_path / "s.toml"
    d = base()
    d["responses"]["ucs"]["tolerance"] = 0.002
    d["responses"]["q_100kPa"]["tolerance"] = 0.002
    lines = ['[study]', 'name = "serial"', f'runner = "{ANALYTIC}"', 'stages = ["rsm", "optimise", "verify"]',
             'seed = 2', '[factors."card.CVAL"]', 'low = 5.0e3', 'high = 2.0e4', 'limits = [0.0, 1.0e6]',
             '[factors."card.PHI"]', 'low = 0.35', 'high = 0.7', 'limits = [0.0, 1.5]',
             '[responses.ucs]', 'target = 34641.016151377546', 'tolerance = 0.002',
             '[responses.q_100kPa]', 'target = 234641.01615137754', 'tolerance = 0.002',
             '[optimise]', 'restarts = 8', '[verify]', 'rounds = 5', 'shrink = 0.4']
    p.write_text("\n".join(lines) + "\n")
    from spgfem.calibrate.workflow import run_study

    s = load_study(p)
    out = run_study(s, scheduler="serial", out=tmp_path / "out", progress=False)
    res = out["result"]
    assert res["verified"] is True
    assert res["values"]["card.CVAL"] == pytest.approx(1e4, rel=0.02)
    assert res["values"]["card.PHI"] == pytest.approx(0.5235987755982988, rel=0.02)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Response surface, round 1" in md and "Verified: **True**" in md
    assert list((tmp_path / "out").glob("*surface.png")) and list((tmp_path / "out").glob("*pred_vs_sim.png"))
    json.loads((tmp_path / "out" / "summary.json").read_text())
    # rerunning the finished study simulates nothing
    again = run_study(s, scheduler="serial", out=tmp_path / "out", progress=False)
    assert again["new_points"] == 0 and again["result"]["values"] == res["values"]


def test_screen_and_ascent_stages(tmp_path):
    """Four factors (two inert) → screening keeps c and φ; ascent moves the box towards the target."""
    def_ = base()
    def_["study"]["runner"] = f"python:{__name__}:four_factor_model"
    def_["study"]["stages"] = ["screen", "ascent", "rsm", "optimise"]
    def_["factors"] = {"card.CVAL": {"low": 2e4, "high": 4e4}, "card.PHI": {"low": 0.6, "high": 0.7},
                       "x.inert1": {"low": 0.0, "high": 1.0}, "x.inert2": {"low": 0.0, "high": 1.0}}
    def_["responses"] = {"ucs": {"target": 34641.016151377546}}
    def_["screen"] = {"keep": 2, "centre": 2}
    def_["ascent"] = {"steps": 4, "step": 0.5}
    from spgfem.calibrate.workflow import run_study

    out = run_study(parse_study(def_), scheduler="serial", out=tmp_path / "o", progress=False)
    assert sorted(out["screen"]["kept"]) == ["card.CVAL", "card.PHI"]
    assert set(out["screen"]["fixed"]) == {"x.inert1", "x.inert2"}
    a = out["ascent"]
    assert a["direction"] == -1  # the centre (c = 30 kPa, φ = 0.65) is far above the target
    errs = [p["error"] for p in a["path"]]
    assert errs[a["best_step"]] < errs[0]
    box = out["rounds"][0]["box"]
    assert box["card.CVAL"][1] < 3e4  # moved down from the screening centre
    assert out["result"]["values"] is not None


def four_factor_model(values):
    from spgfem.calibrate.analytic import mohr_coulomb_strength

    return {"ucs": mohr_coulomb_strength(values)["ucs"] * (1.0 + 0.0 * values["x.inert1"] * values["x.inert2"])}


four_factor_model.parameters = ("card.CVAL", "card.PHI", "x.inert1", "x.inert2")


def test_cli_calibrate_runs_and_resumes(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("\n".join([
        '[study]', 'name = "cli"', f'runner = "{ANALYTIC}"', 'stages = ["rsm", "optimise"]',
        '[factors."card.CVAL"]', 'low = 5.0e3', 'high = 2.0e4', '[factors."card.PHI"]', 'low = 0.35', 'high = 0.7',
        '[responses.ucs]', 'target = 34641.016151377546', '[responses.q_100kPa]', 'target = 234641.01615137754',
        '[optimise]', 'restarts = 4']) + "\n")
    cmd = [sys.executable, "-m", "spgfem.cli", "calibrate", str(p), "--scheduler", "serial", "--no-progress",
           "--out", str(tmp_path / "out")]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "9 new points" in r.stdout and "report" in r.stdout  # face CCD (4 + 4) + centre (reused)
    assert (tmp_path / "out" / "report.md").is_file()
    r2 = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert r2.returncode == 0 and "0 new points" in r2.stdout
