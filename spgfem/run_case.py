"""Build a model, providers and constraints from a validated :class:`spgfem.case.Case`, and run it.

This is the generic driver behind ``spgfem run CASE.toml``; the blade shear test and the virtual
laboratory rigs build on the same pieces.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .case import Case
from .errors import CaseError, UserError
from .model import Model, box_mesh
from .providers import FixedComponents, PrescribedVelocity

COMPONENT = {"x": 0, "y": 1, "z": 2}


def build_model(case: Case) -> Model:
    """The :class:`Model` of a case: mesh from file (gmsh physical groups) or a structured box."""
    parts = {}
    if case.mesh.box is not None:
        b = case.mesh.box
        nodes, cells, faces = box_mesh(b.size, b.divisions, b.origin, b.cell_type)
        if len(case.parts) != 1:
            raise CaseError("a box mesh holds exactly one part; use a mesh file for several parts")
        (name, p), = case.parts.items()
        parts[name] = dict(kind=p.kind, cell_type=b.cell_type, cells=cells,
                           material=case.materials[p.material], options=dict(p.spg))
        return Model.from_arrays(nodes * case.mesh.scale, parts, face_sets=faces)
    import meshio

    path = Path(case.mesh.file)
    if not path.is_file():
        raise CaseError(f"mesh.file {str(path)!r} not found")
    try:
        mesh = meshio.read(path)
    except Exception as exc:
        raise CaseError(f"mesh.file {str(path)!r} could not be read: {exc}") from None
    mesh.points = np.asarray(mesh.points, dtype=float) * case.mesh.scale
    for name, p in case.parts.items():
        group = p.group or name
        parts[group] = dict(kind=p.kind, material=case.materials[p.material], options=dict(p.spg))
    model = Model.from_meshio(mesh, parts)
    # rename groups to part names where they differ
    for name, p in case.parts.items():
        group = p.group or name
        if group != name:
            part = model.parts.pop(group)
            part.name = name
            model.parts[name] = part
    return model


def build_providers(model: Model):
    """One force provider per deformable part."""
    providers = []
    for name, p in model.parts.items():
        if p.kind == "spg":
            try:
                from .spg import SPGOptions, SPGPart
            except ImportError as exc:
                raise UserError(f"part {name!r}: the SPG core is not available ({exc})") from None
            opts = SPGOptions.from_dict(p.options) if p.options else SPGOptions()
            providers.append(SPGPart(model.X, p.node_ids, p.cells, p.cell_type, p.material,
                                     options=opts, name=name))
        elif p.kind == "fem":
            try:
                from .fem import FEMPart
            except ImportError as exc:
                raise UserError(f"part {name!r}: FEM solid parts are not available yet ({exc})") from None
            providers.append(FEMPart(model.X, p, name=name))
        elif p.kind == "rigid":
            raise UserError(f"part {name!r}: rigid parts in case files are not available yet "
                            "(rigid tools come with the blade shear test)")
    return providers


def build_constraints(case: Case, model: Model):
    out = []
    for i, b in enumerate(case.boundary):
        if b.set in model.node_sets:
            ids = model.node_sets[b.set]
        else:
            import difflib

            close = difflib.get_close_matches(b.set, list(model.node_sets), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise CaseError(f"boundary[{i}].set = {b.set!r} is not a node or face set of the mesh{hint} "
                            f"(sets: {', '.join(model.node_sets) or 'none'})")
        comps = tuple(COMPONENT[c] for c in b.components)
        if b.type == "fixed":
            out.append(FixedComponents(ids, (0, 1, 2), name=f"fixed:{b.set}"))
        elif b.type == "spc":
            out.append(FixedComponents(ids, comps, name=f"spc:{b.set}"))
        else:
            vel = [None, None, None]
            for c, val in zip(comps, b.velocity):
                vel[c] = val
            out.append(PrescribedVelocity(ids, tuple(vel), b.rise_time, name=f"velocity:{b.set}"))
    return out


def run(case: Case, out_dir: Path | None = None, progress: bool = True) -> dict:
    """Run a case to its end time; returns the summary dict (also written to summary.json)."""
    import json

    from .integrator import Simulation, new_state
    from .output import RunOutput

    model = build_model(case)
    providers = build_providers(model)
    constraints = build_constraints(case, model)
    state = new_state(model.X)
    sim = Simulation(state, providers, constraints, tssfac=case.run.tssfac, dt=case.run.dt,
                     allow_unstable_dt=case.run.allow_unstable_dt, damping=case.run.damping)
    out_dir = Path(out_dir or case.output.dir)
    inputs = {"case_file": str(case.source) if case.source else None, "case": case.describe()}
    out = RunOutput(out_dir, model, providers, inputs=inputs, vtu=case.output.vtu, deformed=case.output.deformed)

    def save_last_good(s):
        out.write_step(s)
        out.finish(s, status="failed")
        return str(out_dir)

    sim.on_failure = save_last_good
    interval = case.run.output_interval or case.run.end_time / 20.0
    bar = None
    if progress:
        from tqdm import tqdm

        n_est = int(math.ceil(case.run.end_time / sim.dt))
        bar = tqdm(total=n_est, unit="step", desc=case.case.name, mininterval=0.5)

    def tick(s):
        if bar is not None:
            bar.update(1)

    status = "completed"
    try:
        sim.run(end_time=case.run.end_time, n_steps=case.run.max_steps, callback=out.write_step,
                callback_interval=interval, progress=tick if bar is not None else None)
    except KeyboardInterrupt:
        status = "interrupted"
        out.finish(sim, status=status)
        raise
    finally:
        if bar is not None:
            bar.close()
    path = out.finish(sim, status=status)
    return json.loads(path.read_text())
