"""The shear example scripts run as a user would run them, at the tiny test resolution."""
import importlib.util
from pathlib import Path

import pytest

EX = Path(__file__).resolve().parents[1] / "examples"
FAST = dict(stroke=0.02, speed=2.0, output_every=0.005, vtu=False)


def load(name):
    spec = importlib.util.spec_from_file_location(name, EX / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("meshes"))


def test_soil_only_example(tmp_path, cache):
    s = load("shear_soil_only").main("tiny", tmp_path, mesh_cache=cache, **FAST)
    assert s["results"]["max_force_N"] > 0


def test_sites_example(tmp_path, cache):
    # the composite runs are slow (graded soil around the roots): the test takes the first steps only
    res = load("shear_sites").main("tiny", tmp_path, mesh_cache=cache, max_steps=15, **FAST)
    assert set(res) == {"I", "II"}
    assert (tmp_path / "force_displacement_sites.png").stat().st_size > 0


def test_speed_study_example(tmp_path, cache):
    cmp = load("shear_speed_study").main("tiny", tmp_path, speeds=(1.0, 2.0), mesh_cache=cache,
                                         **{k: v for k, v in FAST.items() if k != "speed"})
    assert cmp["peak_a"] > 0 and cmp["peak_b"] > 0 and "passed" in cmp
    assert (tmp_path / "force_displacement_soil-only_speeds.png").stat().st_size > 0


def test_speed_study_example_composite(tmp_path, cache):
    cmp = load("shear_speed_study").main("tiny", tmp_path, speeds=(2.0, 4.0), site="II", mesh_cache=cache,
                                         **{k: v for k, v in FAST.items() if k != "speed"})
    assert cmp["peak_a"] > 0 and cmp["peak_b"] > 0
    assert (tmp_path / "II_v2" / "summary.json").is_file() and (tmp_path / "II_v4" / "summary.json").is_file()
    assert (tmp_path / "force_displacement_II_speeds.png").stat().st_size > 0


def test_resolution_study_example(tmp_path, cache):
    rows, change = load("shear_resolution_study").main(("tiny", "tiny"), tmp_path, mesh_cache=cache, **FAST)
    assert change == pytest.approx(0.0, abs=1e-12)  # same resolution twice: deterministic
    assert [r[0] for r in rows] == ["tiny", "tiny"] and rows[0][1] > 0


def test_resolution_study_example_beyond_the_presets(tmp_path, cache):
    """--soil-sizes-mm: the last preset again with a finer soil — more particles, its own directory."""
    rows, change = load("shear_resolution_study").main(("tiny",), tmp_path, mesh_cache=cache, soil_sizes_mm=(12.0,),
                                                       **FAST)
    assert [r[0] for r in rows] == ["tiny", "tiny, soil 12 mm"] and rows[1][1] > 1.5 * rows[0][1]
    assert (tmp_path / "soil-only_tiny_v2_soil12mm" / "summary.json").is_file()
    assert change == pytest.approx(abs(rows[1][2] - rows[0][2]) / rows[0][2]) and change > 0


def test_resolution_study_example_composite(tmp_path, cache):
    rows, change = load("shear_resolution_study").main(("tiny", "tiny"), tmp_path, site="II", mesh_cache=cache,
                                                       **FAST)
    assert change == pytest.approx(0.0, abs=1e-12)
    assert rows[0][2] > 0 and (tmp_path / "II_tiny_v2" / "summary.json").is_file()   # FAST runs at 2 m/s, not the default: named
    assert (tmp_path / "force_displacement_II_resolutions.png").stat().st_size > 0
