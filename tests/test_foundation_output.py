"""Outputs: VTU/PVD round trip through meshio, CSV history, JSON summary."""
import json

import meshio
import numpy as np

from spgfem.integrator import Simulation, new_state
from spgfem.model import Model, box_mesh
from spgfem.output import RunOutput, read_history, read_pvd, von_mises
from spgfem.providers import ForceProvider

CARD = {"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3}


class Pusher(ForceProvider):
    """Constant body force on a node subset, with point and cell fields (exercises the writer)."""

    name = "root"
    energy_kind = "external"

    def __init__(self, model):
        self.model = model
        self.part_name = "root"
        self.ids = model.parts["root"].node_ids

    def add_mass(self, mass):
        mass += self.model.lumped_mass()

    def stable_dt(self, st):
        return 1e-3

    def add_forces(self, st, f):
        f[self.ids, 2] += 1.0

    def point_fields(self):
        s = np.zeros((self.ids.size, 6))
        s[:, 0] = np.arange(self.ids.size)
        return {"stress": (self.ids, s), "eps_p": (self.ids, np.full(self.ids.size, 0.01))}

    def cell_fields(self):
        return {"eroded": np.arange(self.model.parts["root"].n_cells) % 2}

    def history(self):
        return {"force_z": float(self.ids.size)}


def test_vtu_pvd_history_summary_round_trip(tmp_path):
    nodes, cells, faces = box_mesh((1.0, 1.0, 2.0), (2, 2, 2), cell_type="tetra")
    z = nodes[cells].mean(axis=1)[:, 2]
    model = Model.from_arrays(nodes, {"soil": dict(kind="spg", cell_type="tetra", cells=cells[z < 1], material=CARD),
                                      "root": dict(kind="fem", cell_type="tetra", cells=cells[z > 1], material=CARD)},
                              face_sets=faces)
    st = new_state(model.X)
    prov = Pusher(model)
    sim = Simulation(st, [prov])
    out = RunOutput(tmp_path, model, [prov], inputs={"what": "round trip"})
    sim.run(n_steps=10, callback=out.write_step, callback_every=5)
    out.finish(sim)

    entries = read_pvd(tmp_path / "fields.pvd")
    assert [round(t, 6) for t, _ in entries] == [0.0, 0.0045, 0.009]
    mesh = meshio.read(entries[-1][1])
    assert np.allclose(mesh.points, st.X + st.u)
    assert np.allclose(mesh.point_data["displacement"], st.u)
    assert np.allclose(mesh.point_data["velocity"], st.v)
    ids = model.parts["root"].node_ids
    assert np.allclose(mesh.point_data["stress"][ids, 0], np.arange(ids.size))
    assert np.allclose(mesh.point_data["von_mises"], von_mises(mesh.point_data["stress"]))
    assert np.allclose(mesh.point_data["eps_p"][ids], 0.01)
    assert set(np.unique(mesh.point_data["part_id"])) == {0, 1}
    types = [c.type for c in mesh.cells]
    assert types == ["vertex", "tetra"]
    assert np.array_equal(mesh.cells[1].data, model.parts["root"].cells)
    assert np.array_equal(mesh.cell_data["eroded"][1], np.arange(model.parts["root"].n_cells) % 2)

    hist = read_history(tmp_path / "history.csv")
    assert np.array_equal(hist["step"], [0, 5, 10])
    assert np.allclose(hist["root.force_z"], ids.size)
    assert hist["energy_balance_error"].max() < 1e-12

    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 10
    assert summary["inputs"] == {"what": "round trip"}
    assert summary["versions"]["numpy"] == np.__version__
    assert summary["model"]["parts"]["root"]["cells"] == model.parts["root"].n_cells


def test_von_mises_uniaxial_and_shear():
    s = np.array([[3.0, 0, 0, 0, 0, 0], [0, 0, 0, 2.0, 0, 0]])
    assert np.allclose(von_mises(s), [3.0, 2.0 * np.sqrt(3.0)])
