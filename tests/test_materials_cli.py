"""``spgfem material-test``: CSV + plot, clear one-line errors."""
import numpy as np
import pytest

from spgfem.cli import main


def test_material_test_triaxial_csv_and_plot(tmp_path, capsys):
    rc = main(["material-test", "maize_inner_soil", "triaxial", "--confinement", "25e3", "--strain", "0.1",
               "--steps", "100", "--out", str(tmp_path), "--plot"])
    assert rc == 0
    csv = tmp_path / "maize_inner_soil_triaxial.csv"
    data = np.genfromtxt(csv, delimiter=",", names=True)
    assert data["q_Pa"].max() == pytest.approx(166306.16, rel=5e-3)  # B2 reference at 25 kPa
    assert (tmp_path / "maize_inner_soil_triaxial.png").stat().st_size > 5000
    assert "peak q" in capsys.readouterr().out


def test_material_test_strain_csv_and_errors(tmp_path, capsys):
    f = tmp_path / "path.csv"
    np.savetxt(f, np.tile([0, 0, -1e-3, 0, 0, 0], (10, 1)), delimiter=",", header="xx,yy,zz,xy,yz,zx")
    assert main(["material-test", "maize_stem", str(f), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "maize_stem_path.csv").is_file()
    assert main(["material-test", "maize_stme", "triaxial", "--out", str(tmp_path)]) == 2
    assert main(["material-test", "maize_stem", "twist", "--out", str(tmp_path)]) == 2
    assert main(["material-test", "maize_stem", "uniaxial", "--steps", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'maize_stem'" in err and "twist" in err and "--steps" in err
