"""The calibration examples run and give their published / documented numbers."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_wheat_bbd_example(capsys):
    out = load("calibration_wheat_bbd").main()
    assert out["full"].r2 == pytest.approx(0.911475536906509, rel=1e-9)  # not the paper's 0.9711
    # the surface fitted to Table 8 predicts, at the paper's optimum, what the paper's three repeat
    # simulations gave there (3.72-3.74 N); the paper's own eq. (2) does not (3.606 N)
    assert 3.72 <= out["at_paper"]["Table 8 reduced"] <= 3.74
    assert out["at_paper"]["paper eq. (2)"] == pytest.approx(3.6057, abs=1e-4)
    assert len(out["optima"]) > 1 and all(o.desirability == pytest.approx(1.0, abs=1e-6) for o in out["optima"][:5])
