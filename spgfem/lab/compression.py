"""Unconfined and triaxial compression of a soil cylinder (issue #9 item 2).

Specimen: cylinder D × H = 39.1 mm × 80 mm (the usual triaxial specimen of GB/T 50123, H/D ≈ 2),
SPG particles on a structured hexahedral cylinder mesh (:func:`spgfem.lab.common.cylinder_hex_mesh`),
card ``mohr_coulomb`` (default: the example card of VERIFICATION.md B3 also used by the direct shear
rig, c = 10 kPa, φ = ψ = 30°, G = 5 MPa, ν = 0.3, ρ = 2000 kg/m³; not a measured soil).

Platens (z up): *frictionless*, as SPC in z only — the bottom particles have v_z = 0, the top
particles v_z = −V(t) (a ramp over 5 % of the stroke, then V); x and y stay free except two bottom
nodes (the centre node in x and y, one rim node on the x axis in y) and the top centre node (x, y),
which only remove rigid-body modes. Frictionless platens give the homogeneous state that the
material-point driver (:mod:`materials.point_driver`) computes; frictional (rough) platens would
add end restraint and barrelling, which this rig does not model.

Confinement σ₃ (triaxial, σ₃ > 0; σ₃ = 0 is unconfined compression): a follower pressure on the side
surface (:class:`spgfem.lab.common.FollowerPressure`, the current face area vectors each step) and
the same cell pressure on the top platen. Phase 1 (triaxial only): isotropic consolidation — the
pressure ramps to σ₃ over ``consolidation_time`` and is held as long again, the top platen a rigid
plate free in z (:class:`RigidPlateZ`) carrying σ₃·A (:class:`PlateLoad`); damping α_c. Phase 2:
axial compression to ``axial_strain`` at speed V (reached after a ramp over 10 % of the stroke), damping α_c/10 (ζ = 0.05 of the first axial mode).

Measured: axial force F = ½(F_top + F_bottom), the forces the soil puts on the top and bottom platen
particles (their mean cancels the column's inertia and damping force to first order); axial strain
ε_a = δ/H₀; cross-section A = A₀ · mean_side (r/r₀)² (the measured radius of the side particles;
A₀ = Σ V_I / H₀), reported with the standard's constant-volume area A₀/(1 − ε_a) (GB/T 50123,
ASTM D2166) for comparison; deviator q = F/A − σ₃ (compression positive, true stress), peak q.

SPG options: the Lagrangian kernel (measured: the updated kernel, reset every 15 steps, let the
triaxial specimen at σ₃ = 100 kPa collapse — q fell from 179 to 81 kPa at 1.8 % strain, peak 17 %
low; Lagrangian: peak 0.6 % low, monotonic); η = 0.05 (the SPG default). Speed 25 mm/s: at 50 mm/s
the unconfined peak overshoots the plateau by 2.9 % at the yield point (dynamic: 20 mm/s gives
1.8 %), at 25 mm/s by 2.1 %.

Reference: the material-point driver on the same card (:func:`materials.point_driver.unconfined`,
:func:`~materials.point_driver.triaxial`, the peak of q over the same axial strain), and for
``mohr_coulomb`` the closed form q_f = σ₃(N_φ − 1) + 2c√N_φ, N_φ = (1 + sinφ)/(1 − sinφ)
(VERIFICATION.md B3).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from spgfem.errors import UserError

from . import common
from .direct_shear import DEFAULT_CARD as _DS_CARD
from .direct_shear import parse_card_args

NAME = "compression"
TITLE = "unconfined / triaxial compression of a 39.1 × 80 mm soil cylinder vs the material-point result"
MM = 1e-3
KPA = 1e3
DEFAULT_CARD = dict(_DS_CARD)
"""The example card of VERIFICATION.md B3 (c = 10 kPa, φ = ψ = 30°), as in the direct shear rig."""
REAL_SPEED = 0.8 * MM / 60.0
"""0.8 mm/min, a typical strain-controlled compression rate (1 %/min of 80 mm); loading-rate scaling
only records the factor V/v_real."""


@dataclass
class Config:
    """Unconfined / triaxial compression (SI units).

    diameter, height : specimen, m (default 39.1 mm × 80 mm).
    confinements : cell pressures σ₃, Pa (compression positive), one run each; 0 = unconfined
        (default (0,): unconfined compression).
    axial_strain : final axial strain ε_a = δ/H (default 0.05).
    speed : simulated platen speed V, m/s (default 0.025).
    n_across, n_z : particle grid cells across the diameter and over the height.
    consolidation_time : pressure ramp time, s (None: 20 P-wave transits of H).
    damping : α_c of the consolidation, 1/s (None: π c_p / (2H)); compression phase α_c / 10.
    card : material card overrides on :data:`DEFAULT_CARD` (a PHI given without PSI sets PSI = PHI:
        the default card is associated).
    """

    diameter: float = 39.1 * MM
    height: float = 80.0 * MM
    confinements: tuple = (0.0,)
    axial_strain: float = 0.05
    speed: float = 0.025
    n_across: int = 10
    n_z: int = 20
    consolidation_time: float | None = None
    damping: float | None = None
    card: dict = field(default_factory=dict)
    tssfac: float = 0.9
    dilation: float = 1.5
    stabilization_eta: float = 0.05
    kernel_update: str = "lagrangian"
    update_interval: int = 15
    n_output: int = 100
    vtu_every: int = 20
    point_steps: int = 400
    vtu: bool = True

    def material(self) -> dict:
        return common.soil_card(DEFAULT_CARD, self.card)  # associated default: ψ follows a given φ

    def validate(self) -> "Config":
        chk = common.check
        chk(NAME, "diameter", self.diameter, 0, 1.0, unit="m")
        chk(NAME, "height", self.height, 0, 2.0, unit="m")
        conf = tuple(float(s) for s in np.atleast_1d(np.asarray(self.confinements, dtype=float)))
        if len(conf) == 0:
            raise UserError(f"{NAME}: confinements is empty (give 0 for unconfined compression)")
        for s in conf:
            chk(NAME, "confinements", s, 0, 1e8, lo_open=False, unit="Pa", why="0 = unconfined")
        self.confinements = conf
        chk(NAME, "axial_strain", self.axial_strain, 0, 0.3)
        chk(NAME, "speed", self.speed, 0, 10.0, unit="m/s", why="faster is no longer quasi-static")
        for name, lo in (("n_across", 2), ("n_z", 2)):
            v = getattr(self, name)
            if int(v) != v or not lo <= v <= 200:
                raise UserError(f"{NAME}: {name} = {v!r} is outside the allowed range [{lo}, 200] (integer)")
        if self.n_across % 2:
            raise UserError(f"{NAME}: n_across = {self.n_across} must be even (a centre particle on the axis)")
        if self.consolidation_time is not None:
            chk(NAME, "consolidation_time", self.consolidation_time, 0, 10.0, unit="s")
        if self.damping is not None:
            chk(NAME, "damping", self.damping, 0, 1e7, lo_open=False, unit="1/s")
        chk(NAME, "tssfac", self.tssfac, 0, 1)
        chk(NAME, "n_output", self.n_output, 2, 1e5, lo_open=False)
        chk(NAME, "vtu_every", self.vtu_every, 1, 1e6, lo_open=False)
        chk(NAME, "point_steps", self.point_steps, 10, 1e6, lo_open=False)
        if not isinstance(self.card, dict):
            raise UserError(f"{NAME}: card must be a dict of card fields, got {type(self.card).__name__}")
        common.check_spg_card(NAME, self.material())
        return self


# ---------------------------------------------------------------------------------------------
def point_reference(card: dict, confinement: float, axial_strain: float, n_steps: int) -> dict:
    """Peak deviator of the material-point driver on the same path (and the closed form for
    ``mohr_coulomb``)."""
    from materials import point_driver

    if confinement > 0:
        res = point_driver.triaxial(card, confinement, axial_strain, n_steps)
    else:
        res = point_driver.unconfined(card, axial_strain, n_steps)
    q = np.asarray(res.q)
    out = {"peak_q_Pa": float(q.max()), "axial_strain": np.asarray(res.axial_strain), "q": q,
           "driver_unconverged": int(res.driver_unconverged)}
    if card.get("model") == "mohr_coulomb":
        c, phi = float(card["CVAL"]), float(card["PHI"])
        n_phi = (1 + math.sin(phi)) / (1 - math.sin(phi))
        out["closed_form_q_Pa"] = confinement * (n_phi - 1) + 2 * c * math.sqrt(n_phi)
    return out


class Platen:
    """Frictionless platen: v_z = −V·ramp(t − t0) on its nodes (0 before ``start``); ``fix_xy``
    nodes also get v_x = v_y = 0 and ``fix_y`` nodes v_y = 0 (rigid-body modes only)."""

    def __init__(self, ids, speed, rise, fix_xy=(), fix_y=(), name="platen"):
        self.ids = np.ascontiguousarray(ids, np.int64)
        self.fix_xy = np.ascontiguousarray(fix_xy, np.int64)
        self.fix_y = np.ascontiguousarray(fix_y, np.int64)
        self.speed, self.rise, self.t0, self.name = float(speed), float(rise), None, name
        self.active = True

    def start(self, t0):
        self.t0 = float(t0)

    def vz(self, t):
        if self.t0 is None or self.speed == 0.0:
            return 0.0
        r = min(1.0, max(0.0, (t - self.t0) / self.rise)) if self.rise > 0 else 1.0
        return -self.speed * r

    def displacement(self, t):
        if self.t0 is None or t <= self.t0 or self.speed == 0.0:
            return 0.0
        s = t - self.t0
        if s <= self.rise:
            return 0.5 * self.speed * s * s / self.rise
        return self.speed * (s - 0.5 * self.rise)

    def apply(self, state, v, t_half):
        if self.active:
            v[self.ids, 2] = self.vz(t_half)
        v[self.fix_xy, 0] = 0.0
        v[self.fix_xy, 1] = 0.0
        v[self.fix_y, 1] = 0.0


def run_one(cfg: Config, sigma3: float, out_dir: Path | None, progress: bool = True) -> dict:
    """One confinement: (consolidation,) compression. Returns the curve and the run's numbers."""
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import Model
    from spgfem.output import RunOutput
    from spgfem.spg import SPGOptions, SPGPart

    R, H = 0.5 * cfg.diameter, cfg.height
    X, cells, sets, side_quads = common.cylinder_hex_mesh(R, H, cfg.n_across, cfg.n_z)
    card = cfg.material()
    model = Model.from_arrays(X, {"soil": dict(kind="spg", cell_type="hexahedron", cells=cells, material=card)})
    p = model.parts["soil"]
    spg = SPGPart(model.X, p.node_ids, p.cells, p.cell_type, p.material,
                  options=SPGOptions(dilation=cfg.dilation, stabilization_eta=cfg.stabilization_eta,
                                     kernel_update=cfg.kernel_update, update_interval=cfg.update_interval), name="soil")
    X = model.X
    top, bottom, side = sets["top"], sets["bottom"], sets["side"]
    rxy = np.hypot(X[:, 0], X[:, 1])
    c_bot = bottom[np.argmin(rxy[bottom])]
    c_top = top[np.argmin(rxy[top])]
    on_x = bottom[(np.abs(X[bottom, 1]) < 1e-9 * R) & (X[bottom, 0] > 0.5 * R)]
    A0 = float(spg.V_init.sum()) / H
    c_p = math.sqrt(spg.C / spg.rho)
    alpha_c = math.pi * c_p / (2 * H) if cfg.damping is None else float(cfg.damping)
    alpha_s = alpha_c / 10.0
    t_c = cfg.consolidation_time if cfg.consolidation_time is not None else 20.0 * H / c_p
    stroke = cfg.axial_strain * H
    rise = 0.1 * stroke / cfg.speed
    top_platen = Platen(top, cfg.speed, rise, fix_xy=[c_top], name="top_platen")
    bot_platen = Platen(bottom, 0.0, 0.0, fix_xy=[c_bot], fix_y=on_x, name="bottom_platen")
    providers = [spg]
    cons = [bot_platen, top_platen]
    plate = None
    if sigma3 > 0:
        providers += [common.FollowerPressure(side_quads, sigma3, rise_time=t_c, name="cell_pressure"),
                      common.PlateLoad(top, A0, sigma3, rise_time=t_c, name="cap_pressure")]
        plate = common.RigidPlateZ(top, fixed_xy=False, name="top_cap")
        top_platen.active = False
        cons.append(plate)
    state = new_state(X)
    sim = Simulation(state, providers, cons, tssfac=cfg.tssfac, damping=alpha_c)
    f = sim.f_k[0]
    mid = side  # all side particles (frictionless platens: a homogeneous state)
    r0m = rxy[mid]
    rec = {"axial_strain": [], "q": [], "q_const_volume_area": [], "axial_force": [], "area": [], "time": []}

    def measure(s):
        t = s.state.t
        d = top_platen.displacement(t)
        ft = float(f[top, 2].sum())
        fb = -float(f[bottom, 2].sum())
        F = 0.5 * (ft + fb)
        x = X[mid] + s.state.u[mid]
        A = A0 * float(np.mean((np.hypot(x[:, 0], x[:, 1]) / r0m) ** 2))
        ea = d / H
        rec["time"].append(t)
        rec["axial_strain"].append(ea)
        rec["axial_force"].append(F)
        rec["area"].append(A)
        rec["q"].append(F / A - sigma3)
        rec["q_const_volume_area"].append(F * (1.0 - ea) / A0 - sigma3)

    out = RunOutput(out_dir, model, providers, inputs={"confinement_Pa": sigma3}, vtu=cfg.vtu,
                    history_name="history.csv") if out_dir is not None else None
    desc = f"{NAME} σ3 = {sigma3 / KPA:g} kPa"
    t_wall = time.perf_counter()
    st1 = "completed"
    if sigma3 > 0:
        st1 = common.run_simulation(sim, 2.0 * t_c, progress=progress, desc=desc + " consolidation")
        sim.constraints.remove(plate)
        top_platen.active = True
    sim.damping = alpha_s
    t0 = state.t
    top_platen.start(t0)
    t_load = stroke / cfg.speed + 0.5 * rise
    st2 = common.run_simulation(sim, t0 + t_load, out=out, measure=measure, interval=t_load / cfg.n_output,
                                progress=progress, desc=desc, vtu_every=cfg.vtu_every,
                                postfix=lambda s: f"q {rec['q'][-1] / KPA:7.2f} kPa" if rec["q"] else "")
    wall = time.perf_counter() - t_wall
    qs = {}
    if out is not None:
        out.history.close()
        qs = common.quasi_static_check(Path(out_dir) / "history.csv")
    arr = {k: np.asarray(v) for k, v in rec.items()}
    k = int(np.argmax(arr["q"]))
    ref = point_reference(card, sigma3, cfg.axial_strain, cfg.point_steps)
    return {"confinement_Pa": sigma3, "curve": arr, "peak_q_Pa": float(arr["q"][k]),
            "peak_axial_strain": float(arr["axial_strain"][k]),
            "peak_q_const_volume_area_Pa": float(arr["q_const_volume_area"].max()),
            "point_driver_peak_q_Pa": ref["peak_q_Pa"], "closed_form_q_Pa": ref.get("closed_form_q_Pa"),
            "relative_error_vs_point_driver": float(arr["q"][k] / ref["peak_q_Pa"] - 1.0),
            "point_curve": {"axial_strain": ref["axial_strain"], "q": ref["q"]},
            "steps": int(state.step), "dt_s": float(sim.dt), "wall_time_s": wall,
            "status": st1 if st1 != "completed" else st2, "quasi_static": qs,
            "damping_consolidation_per_s": alpha_c, "damping_loading_per_s": alpha_s,
            "energy_balance_error": float(sim.energies.balance_error()), "area0_m2": A0,
            "speed_over_p_wave_speed": cfg.speed / c_p, "counts": common.counts(model)}


def run(cfg: Config, out_dir, progress: bool = True) -> dict:
    """Run every confinement; write compression.csv/.png, summary.json and one VTU/PVD series per
    confinement (``sigma3_<kPa>kPa/``); return the summary."""
    cfg.validate()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t_wall = time.perf_counter()
    runs = []
    try:
        for s in cfg.confinements:
            runs.append(run_one(cfg, s, out_dir / f"sigma3_{s / KPA:g}kPa", progress=progress))
    except KeyboardInterrupt:
        if runs:
            _write(cfg, out_dir, runs, "interrupted", time.perf_counter() - t_wall)
        raise
    status = "completed" if all(r["status"] == "completed" for r in runs) else "stopped"
    return _write(cfg, out_dir, runs, status, time.perf_counter() - t_wall)


def _write(cfg, out_dir, runs, status, wall) -> dict:
    ref = max(runs, key=lambda r: r["curve"]["axial_strain"].size)
    cols = {"axial_strain": ref["curve"]["axial_strain"]}
    ys, labels = [], {}
    for r in runs:
        tag = f"{r['confinement_Pa'] / KPA:g}kPa"
        cols[f"q_{tag}_Pa"] = r["curve"]["q"]
        cols[f"axial_force_{tag}_N"] = r["curve"]["axial_force"]
        cols[f"area_{tag}_m2"] = r["curve"]["area"]
        ys.append(f"q_{tag}_Pa")
        labels[f"q_{tag}_Pa"] = f"σ3 = {r['confinement_Pa'] / KPA:g} kPa (SPG)"
    ref_lines = [(r["point_driver_peak_q_Pa"], f"material point, σ3 = {r['confinement_Pa'] / KPA:g} kPa") for r in runs]

    def point_curves(fig, ax):
        for k, r in enumerate(runs):
            pc = r["point_curve"]
            ax.plot(pc["axial_strain"] * 100, pc["q"] / KPA, ":", color=f"C{k}", lw=1.0)

    results = {}
    for r in runs:
        tag = f"{r['confinement_Pa'] / KPA:g}kPa"
        results[f"peak_q_{tag}_Pa"] = r["peak_q_Pa"]
        results[f"point_driver_peak_q_{tag}_Pa"] = r["point_driver_peak_q_Pa"]
        results[f"relative_error_{tag}"] = r["relative_error_vs_point_driver"]
    per = [{k: v for k, v in r.items() if k not in ("curve", "point_curve")} for r in runs]
    summary = {"status": status, "results": results, "per_confinement": per, "config": dataclasses.asdict(cfg),
               "card": cfg.material(), "counts": runs[0]["counts"], "steps": int(sum(r["steps"] for r in runs)),
               "platens": "frictionless (SPC in z only)",
               "quasi_static": {"verdict": all(bool(r["quasi_static"].get("passed", False)) for r in runs),
                                "criterion": "max E_kin/E_int ≤ 0.05 over the loading phase (spgfem.quasistatic)",
                                "loading_rate": {"v_real_m_s": REAL_SPEED, "v_sim_m_s": cfg.speed,
                                                 "factor": cfg.speed / REAL_SPEED}},
               "peak_rss_bytes": common.peak_rss_bytes()}
    return common.write_outputs(out_dir, NAME, cols, summary, x="axial_strain", y=ys, xlabel="axial strain (%)",
                                ylabel="deviator q (kPa)", title=f"compression, D = {cfg.diameter / MM:g} mm, "
                                f"H = {cfg.height / MM:g} mm (dotted: material point)",
                                reference_lines=ref_lines, extra_plots=point_curves, wall_time=wall,
                                scale=(100.0, 1 / KPA), labels=labels)


# ---------------------------------------------------------------------------------------------
def add_arguments(parser) -> None:
    d = Config()
    parser.add_argument("--confinement-kpa", type=float, nargs="+", default=None,
                        help="cell pressures σ3 in kPa, 0 = unconfined (default 0)")
    parser.add_argument("--diameter-mm", type=float, default=d.diameter / MM, help="diameter, mm (default 39.1)")
    parser.add_argument("--height-mm", type=float, default=d.height / MM, help="height, mm (default 80)")
    parser.add_argument("--axial-strain", type=float, default=d.axial_strain, help="final axial strain (default 0.05)")
    parser.add_argument("--speed", type=float, default=d.speed, help="simulated platen speed, m/s (default 0.025)")
    parser.add_argument("--n-across", type=int, default=d.n_across, help="particle cells across the diameter, even (default 10)")
    parser.add_argument("--n-z", type=int, default=d.n_z, help="particle cells over the height (default 20)")
    parser.add_argument("--cohesion-kpa", type=float, default=None, help="card CVAL in kPa (default 10)")
    parser.add_argument("--phi-deg", type=float, default=None, help="card PHI in degrees (default 30)")
    parser.add_argument("--psi-deg", type=float, default=None, help="card PSI in degrees (default 30)")
    parser.add_argument("--card", action="append", default=[], metavar="FIELD=VALUE",
                        help="any card field in SI units, e.g. --card GMOD=8e6 (repeatable)")


def config_from_args(args) -> Config:
    card = parse_card_args(args.card, NAME)
    if args.cohesion_kpa is not None:
        card["CVAL"] = args.cohesion_kpa * KPA
    if args.phi_deg is not None:
        card["PHI"] = math.radians(args.phi_deg)
    if args.psi_deg is not None:
        card["PSI"] = math.radians(args.psi_deg)
    kw = dict(diameter=args.diameter_mm * MM, height=args.height_mm * MM, axial_strain=args.axial_strain,
              speed=args.speed, n_across=args.n_across, n_z=args.n_z, card=card)
    if args.confinement_kpa is not None:
        kw["confinements"] = tuple(s * KPA for s in args.confinement_kpa)
    return Config(**kw).validate()


RESPONSE_BASE = Config(confinements=(0.0, 100 * KPA), vtu=False)


def response(values: dict) -> dict:
    """Calibration response: {``card.CVAL``, ``card.PHI``, ... or a Config field: value} →
    ``peak_q_<σ3>kPa`` (Pa) for each confinement of the base config (0 and 100 kPa unless
    ``confinements`` is given); ``ucs`` = the unconfined one when 0 is among them."""
    import tempfile

    cfg = common.apply_values(RESPONSE_BASE, values, NAME).validate()
    with tempfile.TemporaryDirectory(prefix="spgfem_compression_") as d:
        s = run(cfg, d, progress=False)
    out = {f"peak_q_{c / KPA:g}kPa": s["results"][f"peak_q_{c / KPA:g}kPa_Pa"] for c in cfg.confinements}
    if "peak_q_0kPa" in out:
        out["ucs"] = out["peak_q_0kPa"]
    return out


response.parameters = ("card.CVAL", "card.PHI", "card.PSI", "card.GMOD", "card.RNU", "card.RO", "speed",
                       "axial_strain", "n_across", "n_z", "confinements")
response.responses = ("ucs", "peak_q_0kPa", "peak_q_50kPa", "peak_q_100kPa", "peak_q_200kPa")
