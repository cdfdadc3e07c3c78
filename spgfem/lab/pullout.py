"""Root pull-out rig: a straight root embedded in a soil box, pulled out at constant speed.

Geometry (issue #9 item 4): soil box x, y ∈ [−B/2, B/2], z ∈ [−H, 0] (default 100 × 100 × 100 mm,
ground surface z = 0), a vertical root of diameter d on the box axis from z = −L (its tip,
embedded length L) to z = +``stick_out`` (the gripped end above the ground). Mesh:
:func:`geometry.fibrous_roots.mesh_box_with_roots` (gmsh ``occ.fragment``, conformal): the soil
tetrahedra's nodes are the SPG particles, the root tetrahedra are FEM, and they SHARE the interface
nodes (:mod:`spgfem.model`: shared-node coupling).

Interface choice — shared nodes (not penalty contact with friction): it is what the existing mesh
machinery supports (the maize stubble is coupled the same way, :mod:`geometry.mesh`), and the
penalty alternative would need an FEM-surface-to-SPG-particle contact that the code does not have
(:mod:`spgfem.contact` has rigid tools and particle–particle contact only). Consequence: the root
cannot slip along its surface; the pull-out happens by failure of the SOIL around the root, so the
interface shear strength τ is the soil's shear strength. Without gravity and overburden the normal
stress on the interface is ≈ 0, and for a Mohr–Coulomb soil sheared in (near) simple shear the
strength is Davis's (1968) τ = c cos φ cos ψ / (1 − sin φ sin ψ) (τ = c for a φ = 0, Tresca, soil;
c cos φ for ψ = 0). A given ``interface_strength`` overrides it.

Boundary conditions: soil bottom fixed, the four sides held normal to themselves (smooth rigid box
walls), the ground surface free; the root's top end face (the grip) moves with v = (0, 0, v_pull),
ramped over max(5 L/c_soil, 0.2 · stroke/v_pull) (the mass-scaled root must not be jerked: its
inertia would add to the grip force). Mass scaling where needed (conventional, IMSCL = 0) to the median soil particle step (the root's small,
stiff tetrahedra would otherwise set a ~50× smaller step; :func:`spgfem.shear._mass_scaling`).

Measured: pull force F = −Σ_grip f_int,z of the root part (N) vs grip displacement; the soil's
force on the interface nodes split into the lateral surface (z > −L) and the tip face (z = −L):
F_lat = −Σ_lateral f_soil,z, F_tip = −Σ_tip f_soil,z. Peak pull-out force = max F.
Reference line: the rigid-plastic bond value F_b = π d L τ (lateral surface only; the tip adds a
reverse end bearing, reported separately).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from spgfem.errors import UserError

from .common import apply_values, check, quasi_static_check, write_outputs
from .root_tension import root_card

NAME = "pullout"
TITLE = "Root pull-out: a straight FEM root in an SPG soil box pulled out; peak force vs π d L τ"
MM = 1e-3

#: default soil: Mohr–Coulomb card with the maize inner soil's elastic constants, cohesion and
#: friction angle (primary paper Table 3: K = 7.96 MPa, G = 1.34 MPa, c = 68.5 kPa, φ = 0.435 rad,
#: bulk density 2640 kg/m³ — the values of materials/library/maize_inner_soil.toml); ψ = 0 (not given).
_K, _G = 7.96e6, 1.34e6
DEFAULT_SOIL = {"model": "mohr_coulomb", "RO": 2640.0, "GMOD": _G,
                "RNU": (3 * _K - 2 * _G) / (2 * (3 * _K + _G)), "PHI": 0.435, "CVAL": 68.5e3, "PSI": 0.0}
SOIL_SOURCE = "primary paper (maize-root-soil-FEM-SPG) Table 3, inner soil (K, G, c, φ, ρ); ψ = 0 assumed"


def soil_card(model: str = "mohr_coulomb", overrides: dict | None = None) -> dict:
    """The soil card: ``mohr_coulomb`` (:data:`DEFAULT_SOIL`) or ``fhwa`` (library card
    ``maize_inner_soil``), with ``overrides``; validated."""
    import materials
    import materials.library as lib

    if model == "mohr_coulomb":
        card = dict(DEFAULT_SOIL)
    elif model == "fhwa":
        card = dict(lib.load("maize_inner_soil"))
    else:
        raise UserError(f"soil_model = {model!r} is not one of mohr_coulomb, fhwa")
    card.update(overrides or {})
    try:
        return materials.get(card["model"]).validate(dict(card))
    except Exception as exc:
        raise UserError(f"soil card ({model}): {exc}") from None


def soil_shear_strength(card: dict) -> float:
    """Shear strength τ (Pa) of the soil in simple shear at zero normal stress (Davis 1968):
    τ = c cos φ cos ψ / (1 − sin φ sin ψ); mohr_coulomb (CVAL, PHI, PSI) or fhwa (COH, PHIMAX, ψ = 0)."""
    if card["model"] == "mohr_coulomb":
        c, phi, psi = float(card["CVAL"]), float(card["PHI"]), float(card.get("PSI", 0.0))
    elif card["model"] == "fhwa_soil":
        c, phi, psi = float(card["COH"]), float(card["PHIMAX"]), 0.0
    else:
        raise UserError(f"pullout: no shear strength formula for soil model {card['model']!r}")
    return c * math.cos(phi) * math.cos(psi) / (1.0 - math.sin(phi) * math.sin(psi))


@dataclass
class Config:
    """Root pull-out test (SI units).

    box_width : B (x and y), m; box_depth : H, m.
    root_card_name, root_card : the root's card and overrides (default ``maize_root_level_4``).
    diameter : d, m (> 0); embedded_length : L, m (0 < L < H − 2 d: a root longer than the box is
        refused); stick_out : root above the ground (the grip), m.
    soil_model : "mohr_coulomb" (default card :data:`DEFAULT_SOIL`) or "fhwa" (``maize_inner_soil``);
        card : overrides of the soil card fields (e.g. {"CVAL": 20e3, "PHI": 0.0}).
    interface_strength : τ for the reference line π d L τ, Pa (None: the soil's, see module docstring).
    speed : simulated pull speed, m/s (> 0); real_speed : the test's (reported), m/s.
    stroke : pull distance, m.
    soil_size : particle spacing away from the root, m; root_size_factor : element size on the
        root surface / root radius; growth : size increase per metre away from the root.
    bond_fs : SPG bond failure FS (effective plastic strain), as :mod:`spgfem.shear`.
    damping : mass-proportional damping, 1/s.
    """

    box_width: float = 100.0 * MM
    box_depth: float = 100.0 * MM
    root_card_name: str = "maize_root_level_4"
    root_card: dict = field(default_factory=dict)
    diameter: float = 4.0 * MM
    embedded_length: float = 50.0 * MM
    stick_out: float = 5.0 * MM
    soil_model: str = "mohr_coulomb"
    card: dict = field(default_factory=dict)
    interface_strength: float | None = None
    speed: float = 0.02
    real_speed: float = 10.0 * MM / 60.0
    stroke: float = 3.0 * MM
    soil_size: float = 12.0 * MM
    root_size_factor: float = 0.5
    growth: float = 0.4
    bond_fs: float = 0.3
    damping: float = 0.0
    tssfac: float = 0.9
    samples: int = 200
    vtu_every: int = 10
    vtu: bool = True

    def validate(self) -> "Config":
        check(NAME, "box_width", self.box_width, 0.0, 1.0, unit="m")
        check(NAME, "box_depth", self.box_depth, 0.0, 1.0, unit="m")
        check(NAME, "diameter", self.diameter, 0.0, self.box_width / 4, unit="m", why="a quarter of the box width")
        check(NAME, "embedded_length", self.embedded_length, 0.0, None, unit="m")
        if not (self.embedded_length < self.box_depth - 2 * self.diameter):
            raise UserError(f"{NAME}: the root is longer than the box: embedded_length = "
                            f"{self.embedded_length * 1e3:g} mm must be < box_depth − 2 d = "
                            f"{(self.box_depth - 2 * self.diameter) * 1e3:g} mm (the tip must stay in the soil)")
        check(NAME, "stick_out", self.stick_out, 0.0, 0.1, unit="m")
        check(NAME, "speed", self.speed, 0.0, 5.0, unit="m/s")
        check(NAME, "real_speed", self.real_speed, 0.0, 5.0, unit="m/s")
        check(NAME, "stroke", self.stroke, 0.0, self.embedded_length, unit="m")
        check(NAME, "soil_size", self.soil_size, 0.0, self.box_width / 3, unit="m")
        check(NAME, "root_size_factor", self.root_size_factor, 0.0, 1.0)
        check(NAME, "growth", self.growth, 0.0, 10.0)
        check(NAME, "bond_fs", self.bond_fs, 0.0, None)
        check(NAME, "damping", self.damping, 0.0, None, lo_open=False)
        check(NAME, "tssfac", self.tssfac, 0.0, 1.0)
        check(NAME, "samples", self.samples, 9, 100000, lo_open=False)
        check(NAME, "vtu_every", self.vtu_every, 1, None, lo_open=False)
        if self.interface_strength is not None:
            check(NAME, "interface_strength", self.interface_strength, 0.0, None, unit="Pa")
        soil_card(self.soil_model, self.card)
        root_card(self.root_card_name, self.root_card, None)
        return self

    @property
    def tau(self) -> float:
        return (float(self.interface_strength) if self.interface_strength is not None
                else soil_shear_strength(soil_card(self.soil_model, self.card)))


# ---------------------------------------------------------------------------------------------
def build(cfg: Config):
    """Mesh, model, providers, constraints and node sets of a pull-out run."""
    from geometry.fibrous_roots import StraightRoot, mesh_box_with_roots

    from spgfem.fem import FEMOptions, FEMPart
    from spgfem.model import Model, renumber
    from spgfem.providers import FixedComponents
    from spgfem.shear import _mass_scaling
    from spgfem.spg import SPGOptions, SPGPart

    cfg.validate()
    B, H, d, L = cfg.box_width, cfg.box_depth, cfg.diameter, cfg.embedded_length
    root = StraightRoot((0.0, 0.0, cfg.stick_out), (0.0, 0.0, -1.0), L + cfg.stick_out, d)
    t0 = time.perf_counter()
    mesh = mesh_box_with_roots((-B / 2, -B / 2, -H), (B / 2, B / 2, 0.0), [root], soil_size=cfg.soil_size,
                               root_size_factor=cfg.root_size_factor, growth=cfg.growth)
    t_mesh = time.perf_counter() - t0
    scard = soil_card(cfg.soil_model, cfg.card)
    rcard = root_card(cfg.root_card_name, cfg.root_card, None)
    parts = {"soil": dict(kind="spg", cell_type="tetra", cells=mesh.soil, material=scard),
             "root": dict(kind="fem", cell_type="tetra", cells=mesh.roots, material=rcard)}
    nodes, cellsets, perm_sets, _, _ = renumber(mesh.nodes, {k: (v["cell_type"], v["cells"]) for k, v in parts.items()},
                                                node_sets=mesh.node_sets)
    for k, (_, conn) in cellsets.items():
        parts[k]["cells"] = conn
    model = Model.from_arrays(nodes, parts)
    sets = perm_sets
    X = model.X
    ps, pr = model.parts["soil"], model.parts["root"]
    soil = SPGPart(X, ps.node_ids, ps.cells, ps.cell_type, ps.material, name="soil",
                   options=SPGOptions(kernel_update="updated", update_interval=15, bond_failure=1, fs=cfg.bond_fs))
    rootp = FEMPart(X, pr.cells, pr.cell_type, pr.material, name="root", options=FEMOptions(on_inversion="erode"))
    providers = [soil, rootp]
    tol = 1e-6 * H
    grip = pr.node_ids[X[pr.node_ids, 2] > cfg.stick_out - tol]
    inter = sets["interface"]
    tip = inter[X[inter, 2] < -L + tol]
    lateral = inter[X[inter, 2] >= -L + tol]
    cons = [FixedComponents(sets["z_min"], (0, 1, 2), name="soil_bottom"),
            FixedComponents(np.union1d(sets["x_min"], sets["x_max"]), (0,), name="walls_x"),
            FixedComponents(np.union1d(sets["y_min"], sets["y_max"]), (1,), name="walls_y")]
    ms = _mass_scaling(SimpleNamespace(dt_target=None, tssfac=cfg.tssfac), model, providers, {"inner_soil": soil},
                       np.zeros(model.n_nodes, bool))
    info = {"mesh": mesh.quality, "mesh_seconds": t_mesh, "build_seconds": time.perf_counter() - t0,
            "root": root.to_dict()}
    return SimpleNamespace(model=model, providers=providers, constraints=cons, soil=soil, root=rootp,
                           grip=grip, tip=tip, lateral=lateral, mass_scaling=ms, info=info, soil_card=scard,
                           root_card=rcard)


def run(cfg: Config, out_dir, progress: bool = True) -> dict:
    """Run the pull-out test; writes pullout.csv/.png, summary.json, history.csv, fields_*.vtu/.pvd."""
    from spgfem.integrator import Simulation, new_state
    from spgfem.output import RunOutput
    from spgfem.providers import PrescribedVelocity

    from .common import run_simulation

    cfg = cfg.validate()
    t_wall = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    b = build(cfg)
    soil = b.soil
    c_soil = math.sqrt((soil.K_bulk + 4.0 * soil.G_shear / 3.0) / soil.rho)
    rise = max(5.0 * cfg.embedded_length / c_soil, 0.2 * cfg.stroke / cfg.speed)
    end_time = cfg.stroke / cfg.speed + 0.5 * rise
    cons = b.constraints + [PrescribedVelocity(b.grip, (0.0, 0.0, cfg.speed), rise_time=rise, name="grip")]
    state = new_state(b.model.X)
    sim = Simulation(state, b.providers, cons, damping=cfg.damping, **b.mass_scaling.simulation_kwargs())
    f_soil, f_root = sim.f_k[0], sim.f_k[1]
    cols = {k: [] for k in ("time_s", "displacement_m", "pull_force_N", "lateral_force_N", "tip_force_N")}

    def measure(s):
        t = s.state.t
        cols["time_s"].append(t)
        cols["displacement_m"].append(0.5 * cfg.speed * t * t / rise if t < rise else cfg.speed * (t - 0.5 * rise))
        cols["pull_force_N"].append(-float(f_root[b.grip, 2].sum()))
        cols["lateral_force_N"].append(-float(f_soil[b.lateral, 2].sum()))
        cols["tip_force_N"].append(-float(f_soil[b.tip, 2].sum()))

    out = RunOutput(out_dir, b.model, b.providers, inputs={"config": dataclasses.asdict(cfg)}, vtu=cfg.vtu)
    try:
        status = run_simulation(sim, end_time, out=out, measure=measure, interval=end_time / cfg.samples,
                                progress=progress, desc=NAME, vtu_every=cfg.vtu_every,
                                postfix=lambda s: f"F {cols['pull_force_N'][-1] if cols['pull_force_N'] else 0:7.2f} N",
                                on_interrupt=lambda s, status: _finish(cfg, b, cols, sim, out_dir, status, t_wall))
    finally:
        out.history.close()
    return _finish(cfg, b, cols, sim, out_dir, status, t_wall)


def _finish(cfg, b, cols, sim, out_dir, status, t_wall):
    from spgfem.quasistatic import loading_rate_scaling

    from .common import counts, peak_rss_bytes

    a = {k: np.asarray(v, float) for k, v in cols.items()}
    d, L = cfg.diameter, cfg.embedded_length
    tau = cfg.tau
    F_ref = math.pi * d * L * tau
    k = int(np.argmax(a["pull_force_N"])) if a["pull_force_N"].size else 0
    peak = float(a["pull_force_N"][k]) if a["pull_force_N"].size else math.nan
    lat = float(a["lateral_force_N"].max()) if a["lateral_force_N"].size else math.nan
    tip = float(a["tip_force_N"].max()) if a["tip_force_N"].size else math.nan
    h_root = cfg.root_size_factor * d / 2
    res = {"peak_pullout_force_N": peak,
           "displacement_at_peak_m": float(a["displacement_m"][k]) if a["pull_force_N"].size else math.nan,
           "peak_lateral_force_N": lat, "peak_tip_force_N": tip,
           "bond_reference_N": F_ref, "interface_strength_Pa": tau,
           "ratio_peak_to_reference": peak / F_ref, "ratio_lateral_to_reference": lat / F_ref,
           "root_surface_mesh_size_m": h_root,
           "root_strength_N": float(b.root_card.get("SIGY", math.nan)) * math.pi * d * d / 4}
    c = counts(b.model)
    summary = {
        "status": status, "results": res, "config": dataclasses.asdict(cfg), "soil_card": b.soil_card,
        "root_card": b.root_card, "counts": dict(c, interface_nodes=int(b.lateral.size + b.tip.size)),
        "steps": int(sim.state.step), "time": float(sim.state.t), "dt": float(sim.dt),
        "mass_scaling": b.mass_scaling.summary(), "build": b.info,
        "quasi_static": {"energy_ratio": quasi_static_check(Path(out_dir) / "history.csv"),
                         "loading_rate": loading_rate_scaling(cfg.real_speed, cfg.speed)},
        "reference": {"value_N": F_ref, "formula": "π d L τ (rigid-plastic bond on the lateral surface)",
                      "tau_source": ("given (interface_strength)" if cfg.interface_strength is not None else
                                     "soil card: τ = c cosφ cosψ/(1 − sinφ sinψ) (Davis 1968), zero normal stress"),
                      "interface": "shared nodes (no slip): the soil fails around the root"},
        "peak_rss_bytes": peak_rss_bytes(),
        "outputs": ["history.csv"] + (["fields.pvd"] if cfg.vtu else []),
    }
    return write_outputs(out_dir, NAME, cols, summary, x="displacement_m",
                         y=["pull_force_N", "lateral_force_N", "tip_force_N"],
                         xlabel="grip displacement (mm)", ylabel="force (N)", scale=(1e3, 1.0),
                         labels={"pull_force_N": "pull force", "lateral_force_N": "soil on lateral surface",
                                 "tip_force_N": "soil on tip"},
                         title=f"root pull-out, d = {d * 1e3:g} mm, L = {L * 1e3:g} mm, {cfg.soil_model} soil",
                         reference_lines=[(F_ref, f"π d L τ, τ = {tau / 1e3:.1f} kPa")],
                         wall_time=time.perf_counter() - t_wall)


def add_arguments(parser) -> None:
    g = parser.add_argument_group("root pull-out")
    g.add_argument("--box-mm", type=float, default=Config.box_width / MM, help="box width (x and y), mm")
    g.add_argument("--depth-mm", type=float, default=Config.box_depth / MM, help="box depth, mm")
    g.add_argument("--diameter-mm", type=float, default=Config.diameter / MM, help="root diameter, mm")
    g.add_argument("--length-mm", type=float, default=Config.embedded_length / MM, help="embedded root length, mm")
    g.add_argument("--soil", dest="soil_model", default=Config.soil_model, choices=("mohr_coulomb", "fhwa"),
                   help="soil model")
    g.add_argument("--c-kpa", type=float, default=None, help="override the soil cohesion (CVAL / COH), kPa")
    g.add_argument("--phi-deg", type=float, default=None, help="override the soil friction angle, degrees")
    g.add_argument("--tau-kpa", type=float, default=None, help="interface shear strength τ for the reference, kPa")
    g.add_argument("--speed", type=float, default=Config.speed, help="simulated pull speed, m/s")
    g.add_argument("--stroke-mm", type=float, default=Config.stroke / MM, help="pull distance, mm")
    g.add_argument("--soil-size-mm", type=float, default=Config.soil_size / MM, help="soil particle spacing, mm")


def config_from_args(args) -> Config:
    card = {}
    if args.c_kpa is not None:
        card["CVAL" if args.soil_model == "mohr_coulomb" else "COH"] = args.c_kpa * 1e3
    if args.phi_deg is not None:
        card["PHI" if args.soil_model == "mohr_coulomb" else "PHIMAX"] = math.radians(args.phi_deg)
    return Config(box_width=args.box_mm * MM, box_depth=args.depth_mm * MM, diameter=args.diameter_mm * MM,
                  embedded_length=args.length_mm * MM, soil_model=args.soil_model, card=card,
                  interface_strength=None if args.tau_kpa is None else args.tau_kpa * 1e3, speed=args.speed,
                  stroke=args.stroke_mm * MM, soil_size=args.soil_size_mm * MM)


def response(values: dict) -> dict:
    """Calibration response: {config field / ``card.FIELD`` (soil card): value} → peak pull-out force (N)
    and the displacement at the peak (m). Runs without VTU in a temporary directory."""
    import tempfile

    cfg = apply_values(Config(vtu=False), values, NAME).validate()
    with tempfile.TemporaryDirectory(prefix="spgfem-lab-") as tmp:
        s = run(cfg, tmp, progress=False)
    r = s["results"]
    return {"peak_pullout_force_N": r["peak_pullout_force_N"], "displacement_at_peak_m": r["displacement_at_peak_m"]}


response.parameters = ["diameter", "embedded_length", "speed", "soil_size", "bond_fs", "card.CVAL", "card.PHI",
                       "card.PSI", "card.GMOD"]
response.responses = ["peak_pullout_force_N", "displacement_at_peak_m"]
