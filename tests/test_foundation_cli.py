"""The installed entry point and the CLI's error contract (exit 2, one line)."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "examples" / "cases" / "elastic_block.toml"


def spgfem(*args, cwd=None):
    exe = Path(sys.executable).with_name("spgfem")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "spgfem.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, cwd=cwd or ROOT, timeout=600)


def test_info_lists_versions_and_threads():
    r = spgfem("info", "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    for dep in ("python", "numpy", "scipy", "numba", "scikit-fem", "meshio", "gmsh", "pyvista",
                "matplotlib", "tqdm", "dask"):
        assert info["versions"][dep] != "not installed", dep
    assert info["numba"]["numba_threads"] >= 1
    assert info["numba"]["threading_layer"] in ("omp", "tbb", "workqueue")


@pytest.mark.parametrize("sub", ["info", "check", "verify", "bench", "run"])
def test_help_everywhere(sub):
    r = spgfem(sub, "--help")
    assert r.returncode == 0
    assert "usage:" in r.stdout


def test_bench_help_and_unknown_name():
    assert spgfem("bench", "--help").returncode == 0
    r = spgfem("bench", "no_such_benchmark")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1
    assert "unknown benchmark" in r.stderr


def test_check_accepts_the_example_case():
    r = spgfem("check", str(CASE))
    assert r.returncode == 0, r.stderr
    assert "E" not in re.findall(r"^\s+(\w+) =", r.stdout)  # E, PR were converted to K, G
    assert "K = " in r.stdout and "Pa" in r.stdout and "OK" in r.stdout


def _bad_case(tmp_path, old, new):
    text = CASE.read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new))
    return p


@pytest.mark.parametrize("old,new,expect", [
    ("tssfac = 0.9", "tsfac = 0.9", "did you mean 'tssfac'"),                  # unknown key
    ("E = 5.0e6", "E = -5.0e6", "E = -5e+06 is outside the allowed range"),    # negative modulus
    ("[run]\nend_time = 0.01", "[runn]\nend_time = 0.01", "unknown section [runn]"),
    ("kind = \"spg\"", "kind = \"spgg\"", "did you mean 'spg'"),
    ("end_time = 0.01", "end_time = -0.01", "run.end_time = -0.01 s is outside the allowed range (0, inf)"),
])
def test_check_rejects_malformed_case(tmp_path, old, new, expect):
    r = spgfem("check", str(_bad_case(tmp_path, old, new)))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert expect in lines[0], lines[0]


def test_check_rejects_missing_section(tmp_path):
    text = CASE.read_text()
    start = text.index("[run]")
    end = text.index("[output]")
    p = tmp_path / "no_run.toml"
    p.write_text(text[:start] + text[end:])
    r = spgfem("check", str(p))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["spgfem check: error: missing section [run]"]


def test_check_missing_file():
    r = spgfem("check", "does_not_exist.toml")
    assert r.returncode == 2
    assert "not found" in r.stderr
