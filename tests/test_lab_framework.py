"""The lab framework: rig registry, shared helpers (outputs, run loop, checks, specimens), the CLI."""
import json
import math
import sys
import textwrap

import numpy as np
import pytest

from spgfem import lab
from spgfem.errors import UserError
from spgfem.lab import common


def test_registry_names_and_unknown_rig():
    assert set(lab.RIGS) == {"direct_shear", "compression", "root_tension", "root_shear", "pullout", "composite_box"}
    with pytest.raises(UserError, match="did you mean 'direct_shear'"):
        lab.load("direct_sheer")


def test_check_message_names_field_value_and_range():
    common.check("rig", "speed", 1.0, 0, None)
    with pytest.raises(UserError, match=r"rig: speed = -1 is outside the allowed range \(0, inf\) m/s"):
        common.check("rig", "speed", -1, 0, None, unit="m/s")
    with pytest.raises(UserError, match=r"\[0, 1\]"):
        common.check("rig", "x", 2.0, 0, 1, lo_open=False)
    with pytest.raises(UserError, match="not a number"):
        common.check("rig", "x", "abc", 0, 1)


def test_apply_values_config_and_card_fields():
    from dataclasses import dataclass, field

    @dataclass
    class C:
        speed: float = 1.0
        card: dict = field(default_factory=dict)

    c = common.apply_values(C(card={"RO": 1.0}), {"speed": 2.0, "card.PHI": 0.5, "config.speed": 3.0}, "r")
    assert c.speed == 3.0 and c.card == {"RO": 1.0, "PHI": 0.5}
    with pytest.raises(UserError, match="unknown parameter 'sped'.*did you mean 'speed'"):
        common.apply_values(C(), {"sped": 1.0}, "r")


def test_write_outputs_csv_png_summary(tmp_path):
    cols = {"x": np.arange(4.0), "a": np.arange(4.0) * 2, "b": np.arange(3.0)}
    s = common.write_outputs(tmp_path, "demo", cols, {"results": {"peak": 6.0}}, x="x", y=["a", "b"], xlabel="x",
                             ylabel="y", reference_lines=[(5.0, "ref")], wall_time=1.5, scale=(1e3, 1e-3),
                             extra_plots=lambda fig, ax: ax.text(0, 0, "extra"))
    assert (tmp_path / "demo.png").stat().st_size > 1000
    lines = (tmp_path / "demo.csv").read_text().splitlines()
    assert lines[0] == "x,a,b" and lines[-1].endswith(",")  # b padded with an empty cell
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == s and s["wall_time_s"] == 1.5 and s["rig"] == "demo" and "numpy" in s["versions"]
    assert set(s["outputs"]) >= {"demo.csv", "demo.png", "summary.json"}
    back = common.read_csv(tmp_path / "demo.csv")
    assert math.isnan(back["b"][-1]) and back["a"][-1] == 6.0
    with pytest.raises(ValueError, match="column 'z'"):
        common.write_outputs(tmp_path, "demo", cols, {}, x="z", y="a", xlabel="", ylabel="")


def test_cylinder_hex_mesh_geometry():
    from spgfem.model import hex_volumes

    R, H = 0.02, 0.05
    X, cells, sets, quads = common.cylinder_hex_mesh(R, H, 8, 4)
    v = hex_volumes(X, cells)
    v = v[0] if isinstance(v, tuple) else v
    assert v.min() > 0
    bot = sets["side"][X[sets["side"], 2] == 0.0]
    th = np.sort(np.arctan2(X[bot, 1], X[bot, 0]))
    dth = np.diff(np.append(th, th[0] + 2 * math.pi))
    assert v.sum() == pytest.approx(0.5 * R * R * np.sin(dth).sum() * H, rel=1e-9)  # the inscribed polygon
    assert np.allclose(np.hypot(X[sets["side"], 0], X[sets["side"], 1]), R)
    assert np.allclose(X[sets["top"], 2], H) and np.allclose(X[sets["bottom"], 2], 0.0)
    # side quads point outward
    P = X[quads]
    a = np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1])
    assert np.all(np.einsum("ij,ij->i", a, P.mean(axis=1) * [1, 1, 0]) > 0)
    with pytest.raises(UserError):
        common.cylinder_hex_mesh(-1.0, H, 8, 4)


def test_follower_pressure_and_plate():
    from spgfem.integrator import new_state

    R, H, p = 0.02, 0.05, 1e5
    X, cells, sets, quads = common.cylinder_hex_mesh(R, H, 8, 4)
    st = new_state(X)
    f = np.zeros_like(X)
    common.FollowerPressure(quads, p).add_forces(st, f)
    assert np.allclose(f.sum(axis=0), 0.0, atol=1e-9 * p * R * H)
    # Σ_faces a·x̄ over the vertical side = 2 × the enclosed (polygonal) volume: −Σ f_i·(x_i, y_i, 0) = 2 p V
    bot = sets["side"][X[sets["side"], 2] == 0.0]
    th = np.sort(np.arctan2(X[bot, 1], X[bot, 0]))
    V = 0.5 * R * R * np.sin(np.diff(np.append(th, th[0] + 2 * math.pi))).sum() * H
    assert -np.einsum("ij,ij->", f[:, :2], X[:, :2]) == pytest.approx(2 * p * V, rel=1e-9)
    load = common.PlateLoad(sets["top"], 1e-3, 2e5, rise_time=1.0)
    f[:] = 0.0
    st.t = 0.5
    load.add_forces(st, f)
    assert f[:, 2].sum() == pytest.approx(-0.5 * 2e5 * 1e-3)
    st.mass[:] = 1.0
    st.mass[sets["top"][0]] = 3.0
    v = np.zeros_like(X)
    v[sets["top"], 2] = 1.0
    v[sets["top"][0], 2] = 5.0
    v[sets["top"], 0] = 7.0
    common.RigidPlateZ(sets["top"]).apply(st, v, 0.0)
    n = sets["top"].size
    assert np.allclose(v[sets["top"], 2], (n - 1 + 15.0) / (n + 2)) and np.all(v[sets["top"], 0] == 0.0)


def _spg_column():
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import Model, box_mesh
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGPart

    X, cells, _ = box_mesh((0.01, 0.01, 0.02), (2, 2, 4))
    m = Model.from_arrays(X, {"s": dict(kind="spg", cell_type="hexahedron", cells=cells,
                                        material={"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3})})
    p = m.parts["s"]
    spg = SPGPart(m.X, p.node_ids, p.cells, p.cell_type, p.material)
    top = np.flatnonzero(m.X[:, 2] > 0.02 - 1e-9)
    base = np.flatnonzero(m.X[:, 2] < 1e-9)
    load = common.PlateLoad(top, 1e-4, 1e3, rise_time=1e-3)
    return Simulation(new_state(m.X), [spg, load], [FixedComponents(base), common.RigidPlateZ(top)], damping=500.0)


def test_run_simulation_measures_and_writes(tmp_path):
    from spgfem.output import RunOutput

    sim = _spg_column()
    seen = []
    out = RunOutput(tmp_path, None, sim.providers, vtu=False)
    status = common.run_simulation(sim, 2e-3, out=out, measure=lambda s: seen.append(s.state.t), interval=5e-4,
                                   progress=True, desc="test", postfix=lambda s: "x")
    out.history.close()
    assert status == "completed" and seen[0] == 0.0 and len(seen) == 5 and seen[-1] == pytest.approx(2e-3)
    assert len((tmp_path / "history.csv").read_text().splitlines()) == 1 + 5
    assert common.run_simulation(sim, 1.0, n_steps=3, progress=False) == "stopped (max_steps)"
    assert common.run_simulation(sim, 1.0, stop=lambda s: True, progress=False) == "stopped"


def test_run_simulation_interrupt_saves_partial_outputs():
    sim = _spg_column()
    calls, saved = [], []

    def measure(s):
        calls.append(s.state.step)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        common.run_simulation(sim, 1.0, measure=measure, interval=2e-4, progress=False,
                              on_interrupt=lambda s, status: saved.append((s.state.step, status)))
    assert saved == [(calls[2], "interrupted")]


def test_run_simulation_failure_saves_partial_outputs_with_the_failure_as_status():
    """A SimulationError (e.g. a node pushed through a tool) still writes the rig's outputs."""
    from spgfem.errors import SimulationError

    sim = _spg_column()
    saved = []

    def measure(s):
        if s.state.step >= 5:
            raise SimulationError("tool 'blade': a node penetrated; step 5; node 3; quantity penetration")

    with pytest.raises(SimulationError):
        common.run_simulation(sim, 1.0, measure=measure, interval=2e-4, progress=False,
                              on_interrupt=lambda s, status: saved.append(status))
    assert len(saved) == 1 and saved[0].startswith("failed at step ") and "node 3" in saved[0]


# ---------------------------------------------------------------------------------------------- CLI
FAKE_RIG = textwrap.dedent('''
    from dataclasses import dataclass
    import json, pathlib
    NAME = "fake"
    TITLE = "a fake rig for the CLI test"

    @dataclass
    class Config:
        size: float = 1.0
        vtu: bool = True
        def validate(self):
            if self.size <= 0:
                from spgfem.errors import UserError
                raise UserError(f"fake: size = {self.size} is outside the allowed range (0, inf) mm")
            return self

    def add_arguments(p):
        p.add_argument("--size-mm", type=float, default=1.0, help="size in mm")

    def config_from_args(a):
        return Config(size=a.size_mm).validate()

    def run(cfg, out_dir, progress=True):
        out = pathlib.Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        s = {"status": "completed", "results": {"size_m": cfg.size * 1e-3, "vtu": cfg.vtu, "progress": progress},
             "counts": {"particles": 3}, "steps": 7, "wall_time_s": 0.1}
        (out / "summary.json").write_text(json.dumps(s))
        return s
''')


@pytest.fixture
def fake_rigs(tmp_path, monkeypatch):
    pkg = tmp_path / "fakerigs"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "fake.py").write_text(FAKE_RIG)
    (pkg / "broken.py").write_text("raise RuntimeError('rig exploded at import')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    rigs = dict(lab.RIGS)
    rigs.update({"fake": "fakerigs.fake", "broken": "fakerigs.broken", "missing": "fakerigs.does_not_exist"})
    monkeypatch.setattr(lab, "RIGS", rigs)
    yield tmp_path
    for m in [m for m in sys.modules if m.startswith("fakerigs")]:
        sys.modules.pop(m)


def test_cli_list_reports_unavailable_rigs(fake_rigs, capsys):
    from spgfem.cli import main

    assert main(["lab", "--list"]) == 0
    out = capsys.readouterr().out
    assert "fake" in out and "a fake rig for the CLI test" in out
    assert "broken" in out and "unavailable: RuntimeError: rig exploded at import" in out
    assert "missing" in out and "unavailable: ModuleNotFoundError" in out
    assert "direct_shear" in out and "compression" in out


def test_cli_runs_a_rig_with_its_options(fake_rigs, capsys):
    from spgfem.cli import main

    out_dir = fake_rigs / "out"
    assert main(["lab", "fake", "--size-mm", "5", "--out", str(out_dir), "--no-vtu", "--no-progress"]) == 0
    text = capsys.readouterr().out
    s = json.loads((out_dir / "summary.json").read_text())
    assert s["results"] == {"size_m": 0.005, "vtu": False, "progress": False}
    assert "completed: fake, 3 particles, 7 steps" in text and "size_m = 0.005" in text


def test_cli_errors_are_one_line_exit_2(fake_rigs, capsys):
    from spgfem.cli import main

    assert main(["lab", "fake", "--size-mm", "-1", "--no-progress"]) == 2
    assert "size = -1.0 is outside the allowed range" in capsys.readouterr().err
    assert main(["lab", "broken"]) == 2
    assert "rig 'broken' is unavailable: RuntimeError" in capsys.readouterr().err
    assert main(["lab", "nosuchrig"]) == 2
    assert "unknown rig 'nosuchrig'" in capsys.readouterr().err
    assert main(["lab"]) == 2  # no rig: the list, exit 2


def test_cli_rig_help_lists_rig_and_common_options(capsys):
    from spgfem.cli import main

    with pytest.raises(SystemExit) as e:
        main(["lab", "direct_shear", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "--normal-kpa" in out and "--out" in out and "--no-vtu" in out
