"""The soil rigs of the lab: direct shear box and unconfined/triaxial compression, at tiny resolution."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spgfem.errors import UserError
from spgfem.lab import compression as cm
from spgfem.lab import direct_shear as ds

ROOT = Path(__file__).resolve().parents[1]
TINY_DS = dict(n_across=6, n_z=3, shear_displacement=1.5e-3, n_output=30, vtu_every=10)
TINY_CM = dict(n_across=4, n_z=8, axial_strain=0.01, n_output=30, vtu_every=10)


# ------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, match", [
    (dict(normal_stresses=(100e3, 0.0)), r"normal_stresses = 0.0 is outside the allowed range \(0, 1e\+08\] Pa"),
    (dict(normal_stresses=(-50e3,)), "normal_stresses = -50000.0"),
    (dict(normal_stresses=()), "normal_stresses is empty"),
    (dict(diameter=0.0), r"diameter = 0.0 is outside the allowed range \(0, 1\] m"),
    (dict(height=-0.02), "height = -0.02"),
    (dict(speed=0.0), r"speed = 0.0 is outside the allowed range \(0, 10\] m/s"),
    (dict(shear_displacement=-1e-3), "shear_displacement"),
    (dict(card={"FRICTION": 0.5}), "unknown card field 'FRICTION'"),
    (dict(card={"PHI": 2.0}), "PHI = 2"),
    (dict(n_z=1), "n_z = 1"),
    (dict(walls="sticky"), "walls = 'sticky' is not one of rough, smooth"),
])
def test_direct_shear_bad_input(kw, match):
    with pytest.raises(UserError, match=match):
        ds.Config(**kw).validate()


@pytest.mark.parametrize("kw, match", [
    (dict(confinements=(-1.0,)), r"confinements = -1.0 is outside the allowed range \[0, 1e\+08\] Pa"),
    (dict(diameter=0.0), "diameter = 0.0"),
    (dict(height=0.0), "height = 0.0"),
    (dict(speed=-1.0), "speed = -1.0"),
    (dict(axial_strain=0.0), "axial_strain = 0.0"),
    (dict(card={"CVALL": 1e4}), "unknown card field 'CVALL'; did you mean 'CVAL'"),
    (dict(n_across=5), "n_across = 5 must be even"),
])
def test_compression_bad_input(kw, match):
    with pytest.raises(UserError, match=match):
        cm.Config(**kw).validate()


def test_cli_refuses_bad_normal_stress(capsys):
    from spgfem.cli import main

    assert main(["lab", "direct_shear", "--normal-kpa", "100", "-5", "--no-progress"]) == 2
    assert "normal_stresses = -5000.0 is outside the allowed range" in capsys.readouterr().err
    assert main(["lab", "direct_shear", "--card", "FOO=1", "--no-progress"]) == 2
    assert "unknown card field 'FOO'" in capsys.readouterr().err


def test_config_from_args_user_units():
    import argparse

    p = argparse.ArgumentParser()
    ds.add_arguments(p)
    cfg = ds.config_from_args(p.parse_args(["--normal-kpa", "25", "75", "--diameter-mm", "50", "--phi-deg", "25",
                                            "--card", "GMOD=8e6"]))
    assert cfg.normal_stresses == (25e3, 75e3) and cfg.diameter == pytest.approx(0.05)
    assert cfg.material()["PHI"] == pytest.approx(math.radians(25)) and cfg.material()["GMOD"] == 8e6
    p = argparse.ArgumentParser()
    cm.add_arguments(p)
    cfg = cm.config_from_args(p.parse_args(["--confinement-kpa", "0", "50", "--cohesion-kpa", "12"]))
    assert cfg.confinements == (0.0, 50e3) and cfg.material()["CVAL"] == 12e3


# ---------------------------------------------------------------------------------- pure functions
def test_fit_mohr_coulomb_and_standard_errors():
    sig = np.array([50e3, 100e3, 200e3, 300e3])
    tau = 10e3 + sig * math.tan(math.radians(30))
    f = ds.fit_mohr_coulomb(sig, tau)
    assert f["c_Pa"] == pytest.approx(10e3, rel=1e-9) and f["phi_deg"] == pytest.approx(30.0, rel=1e-9)
    assert f["c_se_Pa"] == pytest.approx(0.0, abs=1e-6) and f["r2"] == pytest.approx(1.0)
    noisy = tau + np.array([1e3, -1e3, -1e3, 1e3])
    g = ds.fit_mohr_coulomb(sig, noisy)
    # textbook: SE(intercept) = s √(1/n + x̄²/Sxx), s² = Σr²/(n − 2)
    A = np.column_stack([np.ones(4), sig])
    coef = np.linalg.lstsq(A, noisy, rcond=None)[0]
    r = noisy - A @ coef
    s = math.sqrt(r @ r / 2)
    sxx = ((sig - sig.mean()) ** 2).sum()
    assert g["c_se_Pa"] == pytest.approx(s * math.sqrt(0.25 + sig.mean() ** 2 / sxx), rel=1e-9)
    assert math.isnan(ds.fit_mohr_coulomb(sig[:2], tau[:2])["c_se_Pa"])  # two points: no error estimate


def test_expected_strength_davis():
    card = dict(ds.DEFAULT_CARD)
    e = ds.expected_strength(card)  # ψ = φ: the card's own c and φ
    assert e["c_Pa"] == pytest.approx(card["CVAL"]) and e["phi_deg"] == pytest.approx(30.0)
    e0 = ds.expected_strength(dict(card, PSI=0.0))  # ψ = 0: τ = c cosφ + σ sinφ
    assert e0["c_Pa"] == pytest.approx(card["CVAL"] * math.cos(card["PHI"]))
    assert math.tan(e0["phi_rad"]) == pytest.approx(math.sin(card["PHI"]))


def test_point_reference_is_the_closed_form():
    r = cm.point_reference(dict(cm.DEFAULT_CARD), 100e3, 0.05, 200)
    assert r["peak_q_Pa"] == pytest.approx(r["closed_form_q_Pa"], rel=1e-6)
    assert r["closed_form_q_Pa"] == pytest.approx(234641.01615137754, rel=1e-12)


# ------------------------------------------------------------------------------------ tiny runs
def test_direct_shear_tiny_run(tmp_path):
    cfg = ds.Config(normal_stresses=(50e3, 150e3), **TINY_DS)
    s = ds.run(cfg, tmp_path, progress=False)
    assert s["status"] == "completed"
    for f in ("direct_shear.csv", "direct_shear.png", "summary.json", "sigma_50kPa/fields.pvd",
              "sigma_150kPa/history.csv"):
        assert (tmp_path / f).is_file(), f
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["results"] == s["results"]
    p50, p150 = s["results"]["peak_tau_50kPa_Pa"], s["results"]["peak_tau_150kPa_Pa"]
    # tiny (6 × 3 cells, 1.5 mm): the peaks are near c + σn tanφ, not a verification (LAB_direct_shear is)
    for sg, p in ((50e3, p50), (150e3, p150)):
        assert p == pytest.approx(10e3 + sg * math.tan(math.radians(30)), rel=0.15)
    assert s["results"]["c_Pa"] > 0 and 20 < s["results"]["phi_deg"] < 40
    assert all(p["quasi_static"]["passed"] for p in s["per_load"])
    assert s["counts"]["particles"] == 7 * 7 * 4
    cols = np.loadtxt(tmp_path / "direct_shear.csv", delimiter=",", skiprows=1)
    assert cols.shape[1] == 7 and cols[-1, 0] == pytest.approx(1.5e-3, rel=1e-6)


def test_direct_shear_smooth_walls_and_even_grid(tmp_path):
    cfg = ds.Config(normal_stresses=(100e3,), walls="smooth", vtu=False, **dict(TINY_DS, n_z=4))
    s = ds.run(cfg, tmp_path, progress=False)
    assert s["per_load"][0]["specimen"]["gap_nodes"] == 4 * 6
    assert s["results"]["peak_tau_100kPa_Pa"] == pytest.approx(10e3 + 100e3 * math.tan(math.radians(30)), rel=0.15)


def test_compression_tiny_unconfined_vs_point(tmp_path):
    cfg = cm.Config(confinements=(0.0,), **TINY_CM)
    s = cm.run(cfg, tmp_path, progress=False)
    assert s["status"] == "completed" and (tmp_path / "compression.png").is_file()
    assert (tmp_path / "sigma3_0kPa" / "fields.pvd").is_file()
    r = s["results"]
    assert r["point_driver_peak_q_0kPa_Pa"] == pytest.approx(34641.016, rel=1e-5)
    assert r["peak_q_0kPa_Pa"] == pytest.approx(r["point_driver_peak_q_0kPa_Pa"], rel=0.10)


def test_response_functions_validate_names():
    from spgfem.calibrate.runners import PythonRunner

    run = PythonRunner("python:spgfem.lab.direct_shear:response", {"peak_tau_100kPa": {}})
    fn = run.function()
    assert "card.CVAL" in fn.parameters and "peak_tau_100kPa" in fn.responses
    with pytest.raises(UserError, match="unknown parameter 'card_CVAL'"):
        ds.response({"card_CVAL": 1e4})


def test_calibration_study_file_is_accepted(tmp_path):
    from spgfem.calibrate.study import load_study

    st = load_study(ROOT / "examples" / "calibration_direct_shear.toml")
    assert st.runner_spec == "python:spgfem.lab.direct_shear:response"
    assert {f.name for f in st.factors} == {"card.CVAL", "card.PHI"}
    st.runner.validate(st.factors)
    bad = (ROOT / "examples" / "calibration_direct_shear.toml").read_text().replace('"card.PHI"', '"card.PHII"')
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(UserError, match="card.PHII"):
        s = load_study(tmp_path / "bad.toml")
        s.runner.validate(s.factors)


@pytest.mark.parametrize("name", ["lab_direct_shear", "lab_compression", "lab_direct_shear_roots"])
def test_example_scripts_tiny(name, tmp_path):
    env = dict(os.environ, SPGFEM_EXAMPLE_TINY="1", NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, str(ROOT / "examples" / f"{name}.py"), "--out", str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "summary.json").is_file()

