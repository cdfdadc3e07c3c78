"""Root tension rig: a meshed root clamped at both ends and pulled apart at constant speed.

Specimen (issue #9 item 3): a straight root of diameter ``d`` and free length ``L`` between the
grips, FEM linear tetrahedra (:func:`spgfem.fem.meshes.cylinder_tets`, gmsh, target size ``h``),
axis = z, z ∈ [0, L]. Material: an ``isotropic_plastic`` root card (default
``materials.library.load("maize_root_level_4")``: primary paper Table 4, level 4, G = 223.85 MPa,
BULK = 485 MPa, SIGY = 14.3 MPa, ETAN = 0.65 MPa) with an erosion criterion added
(:mod:`materials.erosion`, default MXEPS = 0.5, the value :mod:`spgfem.shear` uses for the roots;
the paper gives no failure strain) so that the root breaks.

Boundary conditions (the grips of a tensile tester): every node of the face z = 0 is fixed
(u = 0), every node of the face z = L moves with v = (0, 0, v_pull) — clamped, the ends cannot
contract laterally. The pull velocity ramps up linearly over ``rise_time`` = 5 × the axial wave
transit time L/c to avoid a shock. Light mass-proportional damping α = 2ζω₁ with
ω₁ = π c_bar / (2L), c_bar = √(E/ρ) (the first axial mode), ζ = ``damping_ratio``.

Measured: the pull force F = −Σ_{i ∈ top} f_int,z(i) (the FEM part's internal force on the
pulled nodes, N), the grip displacement δ = v·t (ramp included), the number of eroded elements.
Breaking force F_b = max F over the test; the root counts as broken when the eroded elements
sever it: no chain of intact elements joins the two grips (:class:`Severance`). The run stops when
it is severed and the force has fallen below ``break_fraction`` × F_b (or at the stroke limit
``max_strain`` · L).

Reference (``LAB_root_tension``; root-reinforced-soil PFC2D paper Table 1: tensile strength
T = strength × area): F_b = SIGY · A₀ with A₀ = V₀/L the meshed cross-section (the polygonal
mesh section is smaller than π d²/4; the nominal value is reported too). With ETAN ≪ SIGY the
bar is past Considère's point at yield (dσ/dε < σ), so the peak force is reached at yield and
the root then necks and breaks: F_b ≈ SIGY · A(ε_y) = SIGY · A₀ (1 − 2ν ε_y) ≈ 0.985 SIGY A₀.

Loading rate: the simulated pull speed (default 1 m/s, strain rate v/L = 25 1/s for L = 40 mm)
is far above a testing machine's (``real_speed``, default 10 mm/min — an assumed typical value,
the project's papers give none for root tension); the material has no rate effects, and the
quasi-static check (max E_kin/E_int ≤ 0.05 over the loading phase) is reported in the summary.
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

NAME = "root_tension"
TITLE = "Root tension: a meshed root clamped at both ends pulled apart; force–displacement, breaking force"
MM = 1e-3
REFERENCE_SOURCE = ("root-reinforced-soil PFC2D paper Table 1 (tensile strength = strength × area); "
                    "card: primary paper Table 4")


@dataclass
class Config:
    """Root tension test (SI units).

    card_name : material library card of the root (``isotropic_plastic`` or another FEM model).
    card : overrides of card fields, e.g. {"SIGY": 12e6} (Pa).
    diameter : root diameter d, m (> 0).
    length : free length between the grips L, m (> 0, ≥ 2 d).
    mesh_size : target tetrahedron size h, m (≤ d/2).
    speed : simulated pull speed v_pull, m/s (> 0).
    real_speed : the testing machine's speed (only reported, for the loading-rate factor), m/s.
    failure_strain : MXEPS of the erosion criterion (max principal strain at which an element
        erodes, > 0); None keeps the card's own erosion table (no failure if it has none).
    max_strain : stroke limit as a fraction of L (the run stops earlier when the root breaks).
    break_fraction : the run stops once the root is severed and F < break_fraction · F_max (0, 1).
    damping_ratio : ζ of the mass-proportional damping on the first axial mode, [0, 1).
    tssfac : time-step scale factor (0, 1].
    samples : number of curve points over the stroke (CSV, plot).
    vtu_every : write a VTU frame at every n-th curve point.
    vtu : write the VTU/PVD series.
    """

    card_name: str = "maize_root_level_4"
    card: dict = field(default_factory=dict)
    diameter: float = 4.0 * MM
    length: float = 40.0 * MM
    mesh_size: float = 0.8 * MM
    speed: float = 1.0
    real_speed: float = 10.0 * MM / 60.0
    failure_strain: float | None = 0.5
    max_strain: float = 0.3
    break_fraction: float = 0.05
    damping_ratio: float = 0.05
    tssfac: float = 0.9
    samples: int = 300
    vtu_every: int = 10
    vtu: bool = True

    def validate(self) -> "Config":
        check(NAME, "diameter", self.diameter, 0.0, 0.05, unit="m")
        check(NAME, "length", self.length, 0.0, 1.0, unit="m")
        if self.length < 2.0 * self.diameter:
            raise UserError(f"{NAME}: length = {self.length!r} m is shorter than 2 × diameter "
                            f"({2 * self.diameter:g} m): not a tensile specimen")
        check(NAME, "mesh_size", self.mesh_size, 0.0, self.diameter / 2, unit="m",
              why="at least two elements across the radius")
        check(NAME, "speed", self.speed, 0.0, 20.0, unit="m/s")
        check(NAME, "real_speed", self.real_speed, 0.0, 20.0, unit="m/s")
        if self.failure_strain is not None:
            check(NAME, "failure_strain", self.failure_strain, 0.0, 10.0)
        check(NAME, "max_strain", self.max_strain, 0.0, 5.0)
        check(NAME, "break_fraction", self.break_fraction, 0.0, 1.0, hi_open=True)
        check(NAME, "damping_ratio", self.damping_ratio, 0.0, 1.0, lo_open=False, hi_open=True)
        check(NAME, "tssfac", self.tssfac, 0.0, 1.0)
        check(NAME, "samples", self.samples, 9, 100000, lo_open=False)
        check(NAME, "vtu_every", self.vtu_every, 1, None, lo_open=False)
        root_card(self.card_name, self.card, self.failure_strain)
        return self


def root_card(card_name: str, overrides: dict | None = None, failure_strain: float | None = None) -> dict:
    """The root's material card: library card + overrides (+ erosion MXEPS = failure_strain),
    validated; unknown override fields raise UserError naming them."""
    import materials
    import materials.library as lib

    try:
        card = dict(lib.load(card_name))
    except Exception as exc:
        raise UserError(f"card_name = {card_name!r}: {exc}") from None
    model = materials.get(card["model"])
    card.update(overrides or {})  # an unknown field is refused by model.validate below
    if failure_strain is not None:
        ero = dict(card.get("erosion") or {})
        ero["MXEPS"] = float(failure_strain)
        card["erosion"] = ero
    try:
        return model.validate(dict(card))
    except Exception as exc:
        raise UserError(f"root card {card_name!r}: {exc}") from None


def young_modulus(card: dict) -> tuple[float, float]:
    """(E, ν) of a card from its bulk and shear moduli: E = 9KG/(3K + G), ν = (3K − 2G)/(2(3K + G))."""
    import materials

    m = materials.get(card["model"])
    K, G = float(m.bulk_modulus(card)), float(m.shear_modulus(card))
    return 9 * K * G / (3 * K + G), (3 * K - 2 * G) / (2 * (3 * K + G))


def root_mesh(diameter: float, length: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Root specimen along z ∈ [0, length]: (nodes (n, 3) m, tets (n_el, 4))."""
    from spgfem.fem.meshes import cylinder_tets

    return cylinder_tets(diameter / 2, length, h)


def root_model(X, T, card, name: str = "root"):
    """:class:`spgfem.model.Model` with one FEM part and its :class:`spgfem.fem.FEMPart` (an element
    crushed to zero volume erodes instead of stopping the run)."""
    from spgfem.fem import FEMOptions, FEMPart
    from spgfem.model import Model

    model = Model.from_arrays(X, {name: dict(kind="fem", cell_type="tetra", cells=T, material=card)})
    p = model.parts[name]
    part = FEMPart(model.X, p.cells, p.cell_type, p.material, name=name,
                   options=FEMOptions(on_inversion="erode"))
    return model, part


@dataclass
class ClampedRoot:
    """A root specimen along z ∈ [0, L] ready for a rig: card, model, FEM part, the node sets of
    its two end faces (``base`` z = 0, ``top`` z = L), E and ν, the ramp time ``rise`` = 5 L / c
    and the first axial mode ω₁ = π √(E/ρ) / (2 L) (rad/s, the damping reference)."""

    card: dict
    model: object
    part: object
    base: np.ndarray
    top: np.ndarray
    E: float
    nu: float
    rise: float
    w1: float


def clamped_root(cfg) -> ClampedRoot:
    """:class:`ClampedRoot` of a rig config with ``card_name``, ``card``, ``failure_strain``,
    ``length``, ``diameter`` and ``mesh_size`` (root tension and root shear)."""
    card = root_card(cfg.card_name, cfg.card, cfg.failure_strain)
    L = cfg.length
    X, T = root_mesh(cfg.diameter, L, cfg.mesh_size)
    model, part = root_model(X, T, card)
    tol = 1e-9 * L
    base = np.flatnonzero(model.X[:, 2] < tol)
    top = np.flatnonzero(model.X[:, 2] > L - tol)
    E, nu = young_modulus(card)
    return ClampedRoot(card, model, part, base, top, E, nu, rise=5.0 * L / part.c_wave,
                       w1=math.pi * math.sqrt(E / part.rho) / (2.0 * L))


@dataclass
class Curve:
    """Measured points of a rig (lists of floats, SI)."""

    time: list = field(default_factory=list)
    displacement: list = field(default_factory=list)
    force: list = field(default_factory=list)
    eroded: list = field(default_factory=list)

    def arrays(self) -> dict:
        return {k: np.asarray(v, float) for k, v in dataclasses.asdict(self).items()}


def grip_displacement(t: float, v: float, rise: float) -> float:
    """δ(t) of a velocity ramped linearly from 0 to v over ``rise`` s: ½ v t²/rise, then v (t − rise/2)."""
    return 0.5 * v * t * t / rise if t < rise else v * (t - 0.5 * rise)


def broken(curve: Curve, fraction: float) -> bool:
    """After the peak the force fell below ``fraction`` × peak with an element eroded."""
    if len(curve.force) < 3 or curve.eroded[-1] <= 0:
        return False
    fmax = max(curve.force)
    return fmax > 0 and curve.force[-1] < fraction * fmax


class Severance:
    """Is the root cut in two? True when no chain of intact (active) elements connects the node set
    ``a`` to the node set ``b`` (e.g. the two clamped ends): connected components of the node graph
    of the active elements (scipy.sparse.csgraph), recomputed only when the eroded count changes."""

    def __init__(self, part, a, b):
        self.part = part
        self.a = np.asarray(a, np.int64)
        self.b = np.asarray(b, np.int64)
        self._n_eroded = -1
        self._cut = False

    def __call__(self) -> bool:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        p = self.part
        if p.n_eroded == self._n_eroded:
            return self._cut
        self._n_eroded = p.n_eroded
        if p.n_eroded == 0:
            self._cut = False
            return False
        c = p.cells_loc[p.active]
        n = p.node_ids.size
        rows = np.repeat(c[:, :1], c.shape[1] - 1, axis=1).ravel()
        cols = c[:, 1:].ravel()
        g = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))
        _, lab = connected_components(g, directed=False)
        la = set(lab[np.searchsorted(p.node_ids, self.a)].tolist())
        lb = set(lab[np.searchsorted(p.node_ids, self.b)].tolist())
        self._cut = not (la & lb)
        return self._cut


# ---------------------------------------------------------------------------------------------
def run(cfg: Config, out_dir, progress: bool = True) -> dict:
    """Run the tension test; write root_tension.csv/.png, summary.json, fields_*.vtu + fields.pvd,
    history.csv into ``out_dir``; return the summary (results: breaking force, reference SIGY·A₀)."""
    from spgfem.integrator import Simulation, new_state
    from spgfem.output import RunOutput
    from spgfem.providers import FixedComponents, PrescribedVelocity

    from .common import run_simulation

    cfg = cfg.validate()
    t_wall = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = clamped_root(cfg)
    card, model, part, base, top = spec.card, spec.model, spec.part, spec.base, spec.top
    E, nu, rise, w1 = spec.E, spec.nu, spec.rise, spec.w1
    X, L = model.X, cfg.length
    stroke = cfg.max_strain * L
    end_time = stroke / cfg.speed + 0.5 * rise
    state = new_state(X)
    cons = [FixedComponents(base, (0, 1, 2), name="grip_fixed"),
            PrescribedVelocity(top, (0.0, 0.0, cfg.speed), rise_time=rise, name="grip_pull")]
    sim = Simulation(state, [part], cons, tssfac=cfg.tssfac, damping=2.0 * cfg.damping_ratio * w1)
    fk = sim.f_k[0]
    curve = Curve()
    severed = Severance(part, base, top)

    def measure(s):
        curve.time.append(s.state.t)
        curve.displacement.append(grip_displacement(s.state.t, cfg.speed, rise))
        curve.force.append(-float(fk[top, 2].sum()))
        curve.eroded.append(part.n_eroded)

    out = RunOutput(out_dir, model, [part], inputs={"config": dataclasses.asdict(cfg)}, vtu=cfg.vtu)
    status = "completed"
    try:
        st = run_simulation(sim, end_time, out=out, measure=measure, interval=end_time / cfg.samples,
                            progress=progress, desc=NAME, vtu_every=cfg.vtu_every,
                            postfix=lambda s: f"F {curve.force[-1] if curve.force else 0:7.2f} N",
                            stop=lambda s: severed() and broken(curve, cfg.break_fraction),
                            on_interrupt=lambda s, status: _finish(cfg, card, part, curve, sim, out_dir, status,
                                                                   t_wall, E, nu, model, rise, severed()))
        status = "completed (root broken)" if st == "stopped" else st
    finally:
        out.history.close()
    return _finish(cfg, card, part, curve, sim, out_dir, status, t_wall, E, nu, model, rise, severed())


def _finish(cfg, card, part, curve, sim, out_dir, status, t_wall, E, nu, model, rise, is_severed):
    from spgfem.quasistatic import loading_rate_scaling

    from .common import counts, peak_rss_bytes

    a = curve.arrays()
    L, d = cfg.length, cfg.diameter
    A0 = float(part.V0.sum() / L)
    A_nom = math.pi * d * d / 4
    sigy = float(card.get("SIGY", math.nan))
    k = int(np.argmax(a["force"])) if a["force"].size else 0
    Fb = float(a["force"][k]) if a["force"].size else math.nan
    is_broken = bool(is_severed)
    res = {
        "breaking_force_N": Fb,
        "displacement_at_peak_m": float(a["displacement"][k]) if a["force"].size else math.nan,
        "strain_at_peak": float(a["displacement"][k] / L) if a["force"].size else math.nan,
        "broken": bool(is_broken),
        "elongation_at_break": float(a["displacement"][-1] / L) if is_broken else math.nan,
        "reference_strength_area_N": sigy * A0,
        "reference_strength_nominal_area_N": sigy * A_nom,
        "ratio_to_reference": Fb / (sigy * A0) if sigy > 0 else math.nan,
        "tensile_strength_Pa": Fb / A0,
        "area_meshed_m2": A0,
        "area_nominal_m2": A_nom,
        "eroded_elements": int(part.n_eroded),
    }
    summary = {
        "status": status,
        "results": res,
        "config": dataclasses.asdict(cfg),
        "card": card,
        "counts": counts(model),
        "steps": int(sim.state.step),
        "time": float(sim.state.t),
        "dt": float(sim.dt),
        "young_modulus_Pa": E, "poisson_ratio": nu,
        "rise_time_s": rise,
        "quasi_static": {"energy_ratio": quasi_static_check(Path(out_dir) / "history.csv"),
                         "loading_rate": loading_rate_scaling(cfg.real_speed, cfg.speed)},
        "reference": {"value_N": sigy * A0, "formula": "SIGY × A0 (meshed cross-section V0/L)",
                      "source": REFERENCE_SOURCE},
        "peak_rss_bytes": peak_rss_bytes(),
        "outputs": ["history.csv"] + (["fields.pvd"] if cfg.vtu else []),
    }
    return write_outputs(out_dir, NAME, {"time_s": a["time"], "displacement_m": a["displacement"],
                                         "force_N": a["force"], "eroded_elements": a["eroded"]},
                         summary, x="displacement_m", y="force_N", xlabel="grip displacement (mm)",
                         ylabel="pull force (N)", scale=(1e3, 1.0), labels={"force_N": "spgfem FEM root"},
                         title=f"root tension, d = {d * 1e3:g} mm, L = {L * 1e3:g} mm ({cfg.card_name})",
                         reference_lines=[(sigy * A0, "SIGY × A0 (meshed section)"),
                                          (sigy * A_nom, "SIGY × π d²/4")],
                         wall_time=time.perf_counter() - t_wall)


# ---------------------------------------------------------------------------------------------
def add_arguments(parser) -> None:
    g = parser.add_argument_group("root tension")
    g.add_argument("--card", dest="card_name", default=Config.card_name, help="root material card (library name)")
    g.add_argument("--diameter-mm", type=float, default=Config.diameter / MM, help="root diameter, mm")
    g.add_argument("--length-mm", type=float, default=Config.length / MM, help="free length between the grips, mm")
    g.add_argument("--mesh-mm", type=float, default=Config.mesh_size / MM, help="tetrahedron size, mm")
    g.add_argument("--speed", type=float, default=Config.speed, help="simulated pull speed, m/s")
    g.add_argument("--failure-strain", type=float, default=Config.failure_strain,
                   help="erosion MXEPS (max principal strain at break); 0 = keep the card's erosion")
    g.add_argument("--max-strain", type=float, default=Config.max_strain, help="stroke limit, fraction of the length")
    g.add_argument("--sigy-mpa", type=float, default=None, help="override the card's yield stress SIGY, MPa")


def config_from_args(args) -> Config:
    card = {}
    if getattr(args, "sigy_mpa", None) is not None:
        card["SIGY"] = args.sigy_mpa * 1e6
    return Config(card_name=args.card_name, card=card, diameter=args.diameter_mm * MM, length=args.length_mm * MM,
                  mesh_size=args.mesh_mm * MM, speed=args.speed,
                  failure_strain=None if args.failure_strain == 0 else args.failure_strain,
                  max_strain=args.max_strain)


def response(values: dict) -> dict:
    """Calibration response: ``values`` = {config field / ``card.FIELD``: value} → breaking force (N),
    strain at peak and tensile strength F_b/A₀ (Pa). Runs without VTU into a temporary directory."""
    import tempfile

    cfg = apply_values(Config(vtu=False), values, NAME).validate()
    with tempfile.TemporaryDirectory(prefix="spgfem-lab-") as tmp:
        s = run(cfg, tmp, progress=False)
    r = s["results"]
    return {"breaking_force_N": r["breaking_force_N"], "strain_at_peak": r["strain_at_peak"],
            "tensile_strength_Pa": r["tensile_strength_Pa"]}


response.parameters = ["diameter", "length", "mesh_size", "speed", "failure_strain", "card.SIGY", "card.G",
                       "card.BULK", "card.ETAN", "card.RO"]
response.responses = ["breaking_force_N", "strain_at_peak", "tensile_strength_Pa"]
