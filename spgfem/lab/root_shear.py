"""Root shear rig: a root clamped at both ends, cut at mid-span by a rigid cutter moving across it.

Specimen: the root of :mod:`spgfem.lab.root_tension` (FEM tetrahedra along z ∈ [0, L], diameter d,
default level-4 maize card ``maize_root_level_4`` with erosion MXEPS = 0.5), every node of the end
faces z = 0 and z = L fixed (clamped, as the root is held at both ends in a shear box).

Cutter: a rigid plate (box SDF, :func:`spgfem.contact.box_sdf`) of thickness t (along z, the root
axis), width w (along x) and height H (along y), its lower face (the cutting edge, flat) at
y = d/2 + clearance above the root's top line at t = 0, centred at z = ``cut_position`` · L and
x = ``cutter_offset``; it moves in −y at ``speed`` (ramped over ``rise_time`` = 5 L/c) for a stroke
``stroke`` (default 2.5 d). Contact: every root surface node against the cutter
(:class:`spgfem.contact.RigidTool`, LS-DYNA SOFT = 1 penalty, K = the card's bulk modulus, V = the
nodal volume), Coulomb friction FS = ``friction`` (default 0.6, the stubble–blade value of the
primary paper Table 2). Light mass-proportional damping α = 2ζω₁ (ω₁ = π c_bar/(2L)).

A cutter that misses the root is refused before any work (clear message): its x-span must overlap
the root section (|x_c| < w/2 + d/2), its z-span must lie inside the free span (0, L) (not in the
grips), and the stroke must carry the edge past the root's top line (stroke > clearance).

Measured: the cutter force F = reaction_y on the tool (N, the force the root exerts against the
cutter motion) vs the cutter displacement δ; breaking force F_b = max F; the root counts as cut
when the eroded elements sever it (no chain of intact elements joins the two clamps,
:class:`spgfem.lab.root_tension.Severance`); the run stops there.

Reference bracket (limit analysis of the clamped root, a pass/fail check of the rig):

* lower bound, the plastic collapse load of a fixed–fixed beam under the cutter's patch load
  (width t at mid-span): F_c = 8 M_p / (L − t/2), M_p = SIGY · d³/6 (fully plastic moment of a
  circular section). The moment field −M_p at the clamps, +M_p under the cutter is statically
  admissible and the three-hinge mechanism (both clamps and mid-span, rotations θ, 2θ, θ)
  kinematically admissible, so F_c is the exact collapse load of beam theory. The shear–moment
  interaction (V = F_c/2 ≤ 0.33 A τ_y: 0.33 for the quick variant's 20 mm span, 0.21 for the
  default 30 mm) lowers it by a few per cent, so F_c is a lower-bound estimate rather than a strict
  bound; the measured peaks are 2.5–2.8 F_c. A root that is cut has passed its collapse,
  and hardening and membrane action only raise the force after it: F_b ≥ F_c. (Nominal d; the
  meshed section is slightly smaller, which makes the check stricter. Off mid-span the formula is
  still a valid, weaker bound.)
* upper bound, the tensile capacity of the two arms: the cutter segment is held by the two arms
  between cutter and clamps; with free lateral surfaces their sections carry σ_zz and τ only, so the
  traction magnitude is ≤ σ_eq ≤ σ_max = SIGY + ETAN·ε̄p_cap (ε̄p_cap = 1, i.e. 100 % effective
  plastic strain, generous for an element that erodes at MXEPS = 0.5 principal strain; ETAN·1 is
  4.5 % of SIGY for the level-4 card) and the stretched section's area ≤ π d²/4:
  F_b ≤ F_t = 2 σ_max π d²/4. A force above it is inertia or a contact artefact. (ETAN is read as
  the plastic hardening modulus, as the ``isotropic_plastic`` card defines it; for a
  ``plastic_kinematic`` card, where ETAN is the tangent modulus, E_p = E·ETAN/(E − ETAN) is used.)

The double-shear estimate F_ds = 2 · τ_y · A, τ_y = SIGY/√3 (von Mises: pure-shear yield stress),
A = π d²/4, is reported as an INFORMATIVE ratio: a clamped ductile root (ETAN ≪ SIGY) under a blunt
cutter bends (F_c ≪ F_ds) and stretches (membrane force 2 T sin θ, T ≤ σ_max A) before it is cut,
so its peak is not a pure double-shear value.
Measured (``spgfem verify --case LAB_root_shear --quick``, span 20 mm, h = 1.2 mm): F_b = 169.98 N
inside [F_c, F_t] = [67.79, 375.73] N, 0.819 F_ds, peak at 5.12 mm cutter displacement; full (the
defaults, span 30 mm, h = 0.8 mm, 3 723 tets, 147 s): F_b = 121.37 N in [43.58, 375.73] N, 0.585 F_ds.
Loading rate: the real test speed is ``real_speed`` (default 2 mm/s, the cutter speed of the wheat
root–soil shear test, wheat-root-soil-DEM-calibration paper); the simulated cutter runs at ``speed``.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spgfem.errors import UserError

from .common import apply_values, check, quasi_static_check, write_outputs
from .root_tension import Curve, Severance, clamped_root, grip_displacement, root_card

NAME = "root_shear"
TITLE = "Root shear: a clamped root cut at mid-span by a rigid cutter; force–displacement, breaking force"
MM = 1e-3
FRICTION_STUBBLE_BLADE = 0.6   # primary paper Table 2, stubble–blade static friction
REAL_SPEED = 2.0 * MM          # 2 mm/s, wheat-root-soil-DEM-calibration paper (shear test speed)


@dataclass
class Config:
    """Root shear test (SI units).

    card_name, card, diameter, length, mesh_size, failure_strain, damping_ratio, tssfac : as in
        :class:`spgfem.lab.root_tension.Config` (length = free span between the clamps, m).
    cutter_thickness : t along the root axis, m (> 0, < L).
    cutter_width : w across the root (x), m (> 0).
    cutter_height : H, m (> 0; the plate's extent along its motion).
    cut_position : cutter centre along the root as a fraction of L (0.5 = mid-span).
    cutter_offset : cutter centre x relative to the root axis, m.
    clearance : gap between the cutting edge and the root at t = 0, m (> 0).
    stroke : cutter travel, m (None: 2.5 d).
    speed : simulated cutter speed, m/s (> 0); real_speed : the test's, m/s (reported only).
    friction : root–cutter Coulomb friction coefficient [0, 2].
    sdf_spacing : cutter SDF grid spacing, m (None: min(t/8, h/2)).
    samples, vtu_every, vtu : as in root_tension.
    """

    card_name: str = "maize_root_level_4"
    card: dict = field(default_factory=dict)
    diameter: float = 4.0 * MM
    length: float = 30.0 * MM
    mesh_size: float = 0.8 * MM
    failure_strain: float | None = 0.5
    cutter_thickness: float = 4.0 * MM
    cutter_width: float = 12.0 * MM
    cutter_height: float = 10.0 * MM
    cut_position: float = 0.5
    cutter_offset: float = 0.0
    clearance: float = 0.3 * MM
    stroke: float | None = None
    speed: float = 1.0
    real_speed: float = REAL_SPEED
    friction: float = FRICTION_STUBBLE_BLADE
    sdf_spacing: float | None = None
    damping_ratio: float = 0.05
    tssfac: float = 0.9
    samples: int = 300
    vtu_every: int = 10
    vtu: bool = True

    @property
    def stroke_length(self) -> float:
        return 2.5 * self.diameter if self.stroke is None else float(self.stroke)

    def validate(self) -> "Config":
        check(NAME, "diameter", self.diameter, 0.0, 0.05, unit="m")
        check(NAME, "length", self.length, 0.0, 1.0, unit="m")
        check(NAME, "mesh_size", self.mesh_size, 0.0, self.diameter / 2, unit="m",
              why="at least two elements across the radius")
        check(NAME, "cutter_thickness", self.cutter_thickness, 0.0, self.length, hi_open=True, unit="m")
        check(NAME, "cutter_width", self.cutter_width, 0.0, 1.0, unit="m")
        check(NAME, "cutter_height", self.cutter_height, 0.0, 1.0, unit="m")
        check(NAME, "clearance", self.clearance, 0.0, 0.05, unit="m")
        check(NAME, "speed", self.speed, 0.0, 20.0, unit="m/s")
        check(NAME, "real_speed", self.real_speed, 0.0, 20.0, unit="m/s")
        check(NAME, "friction", self.friction, 0.0, 2.0, lo_open=False)
        if self.failure_strain is not None:
            check(NAME, "failure_strain", self.failure_strain, 0.0, 10.0)
        check(NAME, "damping_ratio", self.damping_ratio, 0.0, 1.0, lo_open=False, hi_open=True)
        check(NAME, "tssfac", self.tssfac, 0.0, 1.0)
        check(NAME, "samples", self.samples, 9, 100000, lo_open=False)
        check(NAME, "vtu_every", self.vtu_every, 1, None, lo_open=False)
        if self.sdf_spacing is not None:
            check(NAME, "sdf_spacing", self.sdf_spacing, 0.0, self.cutter_thickness / 4, unit="m")
        check(NAME, "stroke", self.stroke_length, 0.0, 1.0, unit="m")
        self.check_cutter_hits_root()
        root_card(self.card_name, self.card, self.failure_strain)
        return self

    def check_cutter_hits_root(self) -> None:
        """Refuse a cutter that misses the root (see the module docstring)."""
        r, L = self.diameter / 2, self.length
        zc, t = self.cut_position * L, self.cutter_thickness
        if not (abs(self.cutter_offset) < self.cutter_width / 2 + r):
            raise UserError(f"{NAME}: the cutter misses the root: cutter_offset = {self.cutter_offset * 1e3:g} mm "
                            f"puts its x-span [{(self.cutter_offset - self.cutter_width / 2) * 1e3:g}, "
                            f"{(self.cutter_offset + self.cutter_width / 2) * 1e3:g}] mm beside the root "
                            f"section [{-r * 1e3:g}, {r * 1e3:g}] mm")
        if not (zc - t / 2 > 0.0 and zc + t / 2 < L):
            raise UserError(f"{NAME}: the cutter misses the root's free span: cut_position = {self.cut_position!r} "
                            f"puts the cutter at z ∈ [{(zc - t / 2) * 1e3:g}, {(zc + t / 2) * 1e3:g}] mm, outside "
                            f"(0, {L * 1e3:g}) mm between the clamps")
        if not (self.stroke_length > self.clearance):
            raise UserError(f"{NAME}: the cutter never reaches the root: stroke = {self.stroke_length * 1e3:g} mm "
                            f"is not beyond the clearance {self.clearance * 1e3:g} mm")


def build_cutter(cfg: Config, model, rise: float, part_name: str = "root"):
    """The cutter (:class:`spgfem.contact.RigidTool`) against the root's surface nodes; its velocity
    ramps linearly from 0 to −speed (y) over ``rise`` s (a (t, v) table, held after)."""
    import materials

    from spgfem.contact import ContactGroup, RigidTool, box_sdf, surface_nodes

    r = cfg.diameter / 2
    zc = cfg.cut_position * cfg.length
    t, w, H = cfg.cutter_thickness, cfg.cutter_width, cfg.cutter_height
    y0 = r + cfg.clearance
    lo = np.array([cfg.cutter_offset - w / 2, y0, zc - t / 2])
    hi = np.array([cfg.cutter_offset + w / 2, y0 + H, zc + t / 2])
    h_sdf = cfg.sdf_spacing if cfg.sdf_spacing is not None else min(t / 8, cfg.mesh_size / 2)
    grid = box_sdf(lo, hi, h_sdf)
    p = model.parts[part_name]
    surf = surface_nodes(p.cells, p.cell_type)
    K = float(materials.get(p.material["model"]).bulk_modulus(p.material))
    V = model.nodal_volume(part_name)[surf]
    grp = ContactGroup("root", surf, K, V, fs=cfg.friction)
    table = (np.array([0.0, rise]), np.array([[0.0, 0.0, 0.0], [0.0, -cfg.speed, 0.0]]))
    return RigidTool(grid, [grp], velocity=table, name="cutter"), surf


def run(cfg: Config, out_dir, progress: bool = True) -> dict:
    """Run the shear test; writes root_shear.csv/.png, summary.json, history.csv, fields_*.vtu/.pvd."""
    from spgfem.integrator import Simulation, new_state
    from spgfem.output import RunOutput
    from spgfem.providers import FixedComponents

    from .common import run_simulation

    cfg = cfg.validate()
    t_wall = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = clamped_root(cfg)
    card, model, part, end_a, end_b = spec.card, spec.model, spec.part, spec.base, spec.top
    rise, w1 = spec.rise, spec.w1
    X = model.X
    ends = np.concatenate([end_a, end_b])
    cutter, surf = build_cutter(cfg, model, rise)
    end_time = cfg.stroke_length / cfg.speed + 0.5 * rise
    state = new_state(X)
    cons = [FixedComponents(ends, (0, 1, 2), name="clamps")]
    sim = Simulation(state, [part, cutter], cons, tssfac=cfg.tssfac, damping=2.0 * cfg.damping_ratio * w1)
    curve = Curve()
    severed = Severance(part, end_a, end_b)

    def measure(s):
        curve.time.append(s.state.t)
        curve.displacement.append(grip_displacement(s.state.t, cfg.speed, rise))
        curve.force.append(float(cutter.reaction[1]))
        curve.eroded.append(part.n_eroded)

    out = RunOutput(out_dir, model, [part, cutter], inputs={"config": dataclasses.asdict(cfg)}, vtu=cfg.vtu)
    try:
        st = run_simulation(sim, end_time, out=out, measure=measure, interval=end_time / cfg.samples,
                            progress=progress, desc=NAME, vtu_every=cfg.vtu_every,
                            postfix=lambda s: f"F {curve.force[-1] if curve.force else 0:7.2f} N",
                            stop=lambda s: severed(),
                            on_interrupt=lambda s, status: _finish(cfg, card, part, curve, sim, model, out_dir,
                                                                   status, t_wall, surf, severed()))
        status = "completed (root cut)" if st == "stopped" else st
    finally:
        out.history.close()
    return _finish(cfg, card, part, curve, sim, model, out_dir, status, t_wall, surf, severed())


def double_shear_estimate(card: dict, diameter: float) -> float:
    """F_ds = 2 τ_y A, τ_y = SIGY/√3 (von Mises), A = π d²/4 (N)."""
    return 2.0 * float(card["SIGY"]) / math.sqrt(3.0) * math.pi * diameter ** 2 / 4.0


PLASTIC_STRAIN_CAP = 1.0  # ε̄p_cap of the tensile-capacity bound (see the module docstring)


def plastic_collapse_load(card: dict, diameter: float, span: float, cutter_thickness: float) -> float:
    """F_c = 8 M_p / (L − t/2), M_p = SIGY d³/6 (N): collapse of a fixed–fixed circular beam of span L
    under a uniform patch load of width t at mid-span (beam theory, exact: lower = upper bound)."""
    m_p = float(card["SIGY"]) * diameter ** 3 / 6.0
    return 8.0 * m_p / (span - cutter_thickness / 2.0)


def tensile_capacity_bound(card: dict, diameter: float, plastic_strain_cap: float = PLASTIC_STRAIN_CAP) -> float:
    """F_t = 2 (SIGY + E_p·ε̄p_cap) π d²/4 (N): the most the two arms can carry; E_p = ETAN for the
    ``isotropic_plastic`` card (σ_y = SIGY + ETAN ε̄p), E·ETAN/(E − ETAN) for ``plastic_kinematic``."""
    e_p = float(card.get("ETAN", 0.0))
    if card.get("model") == "plastic_kinematic":  # ETAN is the tangent modulus there
        from materials.plastic import pk_moduli, validate_pk

        e_p = pk_moduli(validate_pk(card))[2]
    sigma_max = float(card["SIGY"]) + e_p * plastic_strain_cap
    return 2.0 * sigma_max * math.pi * diameter ** 2 / 4.0


def _finish(cfg, card, part, curve, sim, model, out_dir, status, t_wall, surf, is_severed):
    from spgfem.quasistatic import loading_rate_scaling

    from .common import counts, peak_rss_bytes

    a = curve.arrays()
    k = int(np.argmax(a["force"])) if a["force"].size else 0
    Fb = float(a["force"][k]) if a["force"].size else math.nan
    has_sigy = "SIGY" in card
    Fds = double_shear_estimate(card, cfg.diameter) if has_sigy else math.nan
    Fc = plastic_collapse_load(card, cfg.diameter, cfg.length, cfg.cutter_thickness) if has_sigy else math.nan
    Ft = tensile_capacity_bound(card, cfg.diameter) if has_sigy else math.nan
    cut = bool(is_severed)
    res = {"breaking_force_N": Fb,
           "displacement_at_peak_m": float(a["displacement"][k]) if a["force"].size else math.nan,
           "cut": bool(cut),
           "displacement_at_cut_m": float(a["displacement"][-1]) if cut else math.nan,
           "double_shear_estimate_N": Fds,
           "ratio_to_double_shear": Fb / Fds if Fds > 0 else math.nan,
           "plastic_collapse_load_N": Fc,
           "tensile_capacity_N": Ft,
           "within_limit_bracket": bool(Fc <= Fb <= Ft),
           "eroded_elements": int(part.n_eroded)}
    summary = {
        "status": status, "results": res, "config": dataclasses.asdict(cfg), "card": card,
        "counts": dict(counts(model), contact_nodes=int(surf.size)), "steps": int(sim.state.step),
        "time": float(sim.state.t), "dt": float(sim.dt),
        "quasi_static": {"energy_ratio": quasi_static_check(Path(out_dir) / "history.csv"),
                         "loading_rate": loading_rate_scaling(cfg.real_speed, cfg.speed)},
        "reference": {"bracket_N": [Fc, Ft],
                      "bracket_formula": ["8 M_p/(L − t/2), M_p = SIGY d³/6 (plastic collapse, lower bound)",
                                          f"2 (SIGY + ETAN·{PLASTIC_STRAIN_CAP:g}) π d²/4 (tensile capacity of "
                                          "the two arms, upper bound)"],
                      "double_shear_N": Fds, "formula": "2 · SIGY/√3 · π d²/4 (von Mises τ_y, two shear planes)",
                      "role": "bracket [plastic collapse, tensile capacity] is the check; the double-shear "
                              "value is informative"},
        "peak_rss_bytes": peak_rss_bytes(),
        "outputs": ["history.csv"] + (["fields.pvd"] if cfg.vtu else []),
    }
    return write_outputs(out_dir, NAME, {"time_s": a["time"], "displacement_m": a["displacement"],
                                         "force_N": a["force"], "eroded_elements": a["eroded"]},
                         summary, x="displacement_m", y="force_N", xlabel="cutter displacement (mm)",
                         ylabel="cutter force (N)", scale=(1e3, 1.0), labels={"force_N": "spgfem FEM root"},
                         title=f"root shear, d = {cfg.diameter * 1e3:g} mm, span {cfg.length * 1e3:g} mm",
                         reference_lines=[(Fc, "plastic collapse 8 M_p/(L − t/2) (lower bound)"),
                                          (Ft, "tensile capacity 2 σ_max πd²/4 (upper bound)"),
                                          (Fds, "double shear 2·SIGY/√3·πd²/4 (informative)")],
                         wall_time=time.perf_counter() - t_wall)


def add_arguments(parser) -> None:
    g = parser.add_argument_group("root shear")
    g.add_argument("--card", dest="card_name", default=Config.card_name, help="root material card (library name)")
    g.add_argument("--diameter-mm", type=float, default=Config.diameter / MM, help="root diameter, mm")
    g.add_argument("--length-mm", type=float, default=Config.length / MM, help="free span between the clamps, mm")
    g.add_argument("--mesh-mm", type=float, default=Config.mesh_size / MM, help="tetrahedron size, mm")
    g.add_argument("--speed", type=float, default=Config.speed, help="simulated cutter speed, m/s")
    g.add_argument("--cutter-thickness-mm", type=float, default=Config.cutter_thickness / MM,
                   help="cutter thickness along the root, mm")
    g.add_argument("--cutter-width-mm", type=float, default=Config.cutter_width / MM, help="cutter width, mm")
    g.add_argument("--cut-position", type=float, default=Config.cut_position,
                   help="cutter centre along the root, fraction of the span (0.5 = mid-span)")
    g.add_argument("--cutter-offset-mm", type=float, default=0.0, help="cutter centre beside the root axis, mm")
    g.add_argument("--stroke-mm", type=float, default=None, help="cutter travel, mm (default 2.5 d)")
    g.add_argument("--friction", type=float, default=Config.friction, help="root–cutter friction coefficient")
    g.add_argument("--failure-strain", type=float, default=Config.failure_strain,
                   help="erosion MXEPS; 0 = keep the card's erosion")


def config_from_args(args) -> Config:
    return Config(card_name=args.card_name, diameter=args.diameter_mm * MM, length=args.length_mm * MM,
                  mesh_size=args.mesh_mm * MM, speed=args.speed, cutter_thickness=args.cutter_thickness_mm * MM,
                  cutter_width=args.cutter_width_mm * MM, cut_position=args.cut_position,
                  cutter_offset=args.cutter_offset_mm * MM,
                  stroke=None if args.stroke_mm is None else args.stroke_mm * MM, friction=args.friction,
                  failure_strain=None if args.failure_strain == 0 else args.failure_strain)


def response(values: dict) -> dict:
    """Calibration response: {config field / ``card.FIELD``: value} → breaking force (N) and the
    displacement at the peak (m). Runs without VTU in a temporary directory."""
    import tempfile

    cfg = apply_values(Config(vtu=False), values, NAME).validate()
    with tempfile.TemporaryDirectory(prefix="spgfem-lab-") as tmp:
        s = run(cfg, tmp, progress=False)
    r = s["results"]
    return {"breaking_force_N": r["breaking_force_N"], "displacement_at_peak_m": r["displacement_at_peak_m"]}


response.parameters = ["diameter", "length", "mesh_size", "speed", "friction", "failure_strain",
                       "cutter_thickness", "card.SIGY", "card.G", "card.BULK", "card.ETAN"]
response.responses = ["breaking_force_N", "displacement_at_peak_m"]
