"""Direct shear box (issue #9 item 1): a split cylindrical box sheared at several normal loads.

Specimen: ring D × H = 61.8 mm × 20 mm (the GB/T 50123 direct shear ring, 30 cm² area), SPG
particles on a structured hexahedral cylinder mesh (:func:`spgfem.lab.common.cylinder_hex_mesh`),
material card ``mohr_coulomb`` (default: c = 10 kPa, φ = 30°, ψ = 30°, G = 5 MPa, ν = 0.3,
ρ = 2000 kg/m³ — the example card of VERIFICATION.md B3, an example, not a measured soil).

Box and loading (z up, shear along +x; the split plane is z = H/2):

* the rigid box halves are *prescribed-velocity node sets*, not SDF contact: the particles on the
  lateral surface of the lower half (z < H/2) and its base move with the lower box, v = (V(t), 0, ·)
  (the base also v_z = 0); the lateral particles of the upper half (z > H/2) are held in x and y.
  The lateral particles keep v_z free (a frictionless wall along z). Why: a node set puts the
  shear plane exactly at the split (the rim nodes on z = H/2 are the free gap) and transmits the
  box force without penalty springs, contact chatter or soil squeezing into a gap; penalty contact
  of a 3–4 mm particle grid against two close rigid walls would let the rim particles slip
  through the split and smear the shear plane;
* the normal stress σ_n is applied by a rigid loading plate on the top particles
  (:class:`spgfem.lab.common.RigidPlateZ`: one vertical rigid-body motion, x and y held with the
  upper box) carrying the constant load σ_n·A (:class:`PlateLoad`): force control with a perfect
  servo, so σ_n stays constant while the specimen dilates or contracts;
* phase 1 (consolidation): the load rises linearly to σ_n over ``consolidation_time`` and is held
  for as long again, mass-proportional damping α_c; phase 2 (shear): the lower box accelerates to
  the speed V over 5 % of the stroke and moves ``shear_displacement``, damping α_s = α_c/20.

Measured: shear force T = Σ over the held upper-box particles of the x force the soil puts on them
(= minus the box reaction), shear stress τ = T / A with A = Σ V_I / H the area of the discretised
specimen (0.16 % below πD²/4 at the default resolution; the nominal area is used, as in the
standard, no area correction), plate settlement/heave. Peak τ_f per normal load = max τ over the
stroke; the Mohr–Coulomb line τ_f = c + σ_n tanφ is fitted by linear least squares with the
standard errors of the intercept and slope (s² = Σr²/(n−2), cov = s² (AᵀA)⁻¹; SE(φ) = SE(tanφ)/(1 +
tan²φ)); with two loads the line is exact and the errors are not defined (NaN).

What the fit recovers (reported in the summary as the "expected" line): in a direct shear box the
horizontal plane is the failure plane only for associated flow. For a Mohr–Coulomb soil with
dilatancy ψ the horizontal plane of simple shear at failure carries (Davis 1968, "Theories of
plasticity and the failure of soil masses", in Lee (ed.) Soil Mechanics: Selected Topics)

    τ_f = (σ_n + c cotφ) · sinφ cosψ / (1 − sinφ sinψ),

i.e. an apparent tanφ* = sinφ cosψ/(1 − sinφ sinψ) and c* = c cotφ tanφ*; ψ = φ gives c* = c and
φ* = φ (the default card), ψ = 0 gives τ_f = c cosφ + σ_n sinφ.

SPG options (measured on this rig, 16 × 5 cells, σ_n = 300 kPa unless said): the *Lagrangian*
kernel (operators on the initial configuration). The updated kernel (reference reset every 15
steps) collapsed at 200–300 kPa (τ fell from 148 to 82 kPa at 1.5 mm; with a reset every step τ
peaked 6 % low at 10× the run time). Stabilisation η = 0.005 instead of the SPG default 0.05: with
0.05 the displacement-smoothing penalty of the one-cell shear band at the rim adds a spurious linear
hardening (+1.2 kPa per mm of shear at 50 kPa: τ = 45.6 kPa at 6 mm for 38.9 expected); with 0.005
the post-peak curve is flat (39.0 → 39.5 kPa over 2–6 mm).

Known biases (measured, not hidden; 16 × 5 cells, 4 loads):

* a deficit that grows with σ_n/G: with the default card (G = 5 MPa) the peaks are +1.6, −0.4,
  −1.9, −3.3 % of c + σ_n tanφ at 50, 100, 200, 300 kPa (24 × 7 cells: −3.6 % at 300 kPa; smooth
  walls −3.3 %; kernel dilation 1.2/1.8: −3.8/−2.6 %), with G = 50 MPa +0.6 … −0.1 %. The fitted
  slope comes out low (φ = 28.9°) and the intercept high (c = 12.3 kPa); with G = 50 MPa and η = 0:
  c = 10.33 kPa, φ = 29.93°. Meanwhile the mean particle stress of the layers next to the split
  plane sits on the Mohr–Coulomb line (its fit: c = 10.34 kPa, φ = 30.06° for the default card):
  the material fails correctly, the box force (the nodal-force sum of one half) reads low under
  finite elastic strain. The summary's ``band_diagnostic`` gives that fit next to the box fit;
* an offset ∝ η·G from the displacement-smoothing stabilisation: +2.5 kPa on every peak at
  η = 0.005, G = 50 MPa; +0.4 kPa at η = 0.0005; none at η = 0 (+0.25 kPa expected at the default
  η = 0.005, G = 5 MPa).

Loading rate: the real test shears at 1 mm/min (root-reinforced-soil-PFC2D, §2.2.1); the rig's
default V = 50 mm/s is loading-rate scaling (the card has no rate dependence), checked by the
quasi-static criterion of :mod:`spgfem.quasistatic` (max E_kin/E_int ≤ 0.05 over the loading phase)
and V/c_s (c_s the shear wave speed) in the summary.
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

NAME = "direct_shear"
TITLE = "direct shear box (61.8 mm ring): τ–displacement per normal load, fitted c and φ with standard errors"
MM = 1e-3
KPA = 1e3
REAL_SPEED = 1.0 * MM / 60.0   # 1 mm/min, root-reinforced-soil-PFC2D §2.2.1
DEFAULT_CARD = {"model": "mohr_coulomb", "RO": 2000.0, "GMOD": 5.0e6, "RNU": 0.3,
                "PHI": math.radians(30.0), "CVAL": 10.0e3, "PSI": math.radians(30.0)}
"""Example card of VERIFICATION.md B3 (c = 10 kPa, φ = ψ = 30°); not a measured soil."""


@dataclass
class Config:
    """Direct shear box (SI units).

    diameter, height : ring size, m (default 61.8 mm × 20 mm, GB/T 50123).
    normal_stresses : normal stresses σ_n, Pa, one run each (default 50, 100, 200, 300 kPa).
    shear_displacement : stroke of the lower box, m (default 6 mm ≈ 10 % of D).
    speed : simulated shear speed V, m/s (default 0.05; the real test 1 mm/min).
    n_across, n_z : particle grid: cells across the diameter and over the height (n_z odd, default
        5: the split plane lies mid-cell; even: the rim particles on the split plane move at half
        the box speed, and half of their force counts to the upper box).
    consolidation_time : ramp time of the normal load, s (None: 40 shear-wave transits of H).
    damping : mass-proportional damping α_c of the consolidation, 1/s (None: the first
        shear mode ω₁ = π c_s / (2H)); the shear phase uses α_c / 20.
    walls : "rough" (default: the rim particles move with their box in x and y, z free) or "smooth"
        (:class:`SmoothWall`: only the velocity normal to the wall follows the box; the base and the
        plate stay rough). Measured at 300 kPa: the same peak (−3.3 % vs −3.3 %), at 50 kPa +0.6 %
        vs +1.6 %.
    card : material card overrides on :data:`DEFAULT_CARD` (fields of the card's model; ``model``
        may name another SPG model). The default card is associated (ψ = φ): a PHI given without
        PSI sets PSI = PHI too.
    n_output : number of curve points over the stroke; vtu_every : VTU every this many points.
    """

    diameter: float = 61.8 * MM
    height: float = 20.0 * MM
    normal_stresses: tuple = (50 * KPA, 100 * KPA, 200 * KPA, 300 * KPA)
    shear_displacement: float = 6.0 * MM
    speed: float = 0.05
    n_across: int = 16
    n_z: int = 5
    consolidation_time: float | None = None
    damping: float | None = None
    card: dict = field(default_factory=dict)
    walls: str = "rough"
    tssfac: float = 0.9
    dilation: float = 1.5
    stabilization_eta: float = 0.005
    kernel_update: str = "lagrangian"
    update_interval: int = 15
    n_output: int = 120
    vtu_every: int = 20
    vtu: bool = True

    def material(self) -> dict:
        return common.soil_card(DEFAULT_CARD, self.card)  # associated default: ψ follows a given φ

    def validate(self) -> "Config":
        chk = common.check
        chk(NAME, "diameter", self.diameter, 0, 1.0, unit="m")
        chk(NAME, "height", self.height, 0, 1.0, unit="m")
        sig = tuple(float(s) for s in np.atleast_1d(np.asarray(self.normal_stresses, dtype=float)))
        if len(sig) == 0:
            raise UserError(f"{NAME}: normal_stresses is empty (give at least one normal stress > 0)")
        for s in sig:
            chk(NAME, "normal_stresses", s, 0, 1e8, unit="Pa", why="a normal stress must be > 0")
        if len(set(sig)) != len(sig):
            raise UserError(f"{NAME}: normal_stresses {sig} has duplicates")
        self.normal_stresses = sig
        chk(NAME, "shear_displacement", self.shear_displacement, 0, 0.5 * self.diameter, unit="m",
            why="at most half the diameter")
        chk(NAME, "speed", self.speed, 0, 10.0, unit="m/s", why="faster is no longer quasi-static")
        if int(self.n_across) != self.n_across or not 4 <= self.n_across <= 200:
            raise UserError(f"{NAME}: n_across = {self.n_across!r} is outside the allowed range [4, 200] (integer)")
        if int(self.n_z) != self.n_z or not 2 <= self.n_z <= 100:
            raise UserError(f"{NAME}: n_z = {self.n_z!r} is outside the allowed range [2, 100] (integer)")
        if self.walls not in ("rough", "smooth"):
            raise UserError(f"{NAME}: walls = {self.walls!r} is not one of rough, smooth")
        if self.consolidation_time is not None:
            chk(NAME, "consolidation_time", self.consolidation_time, 0, 10.0, unit="s")
        if self.damping is not None:
            chk(NAME, "damping", self.damping, 0, 1e7, lo_open=False, unit="1/s")
        chk(NAME, "tssfac", self.tssfac, 0, 1)
        chk(NAME, "n_output", self.n_output, 2, 1e5, lo_open=False)
        chk(NAME, "vtu_every", self.vtu_every, 1, 1e6, lo_open=False)
        if not isinstance(self.card, dict):
            raise UserError(f"{NAME}: card must be a dict of card fields, got {type(self.card).__name__}")
        common.check_spg_card(NAME, self.material())
        return self


# ---------------------------------------------------------------------------------------------
def expected_strength(card: dict) -> dict:
    """c*, φ* a direct shear box recovers from a Mohr–Coulomb card (Davis 1968, module docstring)."""
    if card.get("model") != "mohr_coulomb":
        return {}
    phi, c, psi = float(card["PHI"]), float(card["CVAL"]), float(card.get("PSI", 0.0))
    s = math.sin(phi)
    tan_star = s * math.cos(psi) / (1.0 - s * math.sin(psi))
    c_star = c / math.tan(phi) * tan_star if phi > 0 else c
    return {"c_Pa": c_star, "phi_rad": math.atan(tan_star), "phi_deg": math.degrees(math.atan(tan_star)),
            "card_c_Pa": c, "card_phi_deg": math.degrees(phi), "card_psi_deg": math.degrees(psi),
            "source": "Davis (1968): tanφ* = sinφ cosψ/(1 − sinφ sinψ), c* = c cotφ tanφ*"}


def fit_mohr_coulomb(sigma, tau) -> dict:
    """Least-squares line τ = c + σ tanφ with standard errors (module docstring)."""
    sigma = np.asarray(sigma, float)
    tau = np.asarray(tau, float)
    n = sigma.size
    if n < 2 or np.ptp(sigma) <= 0:
        return {"c_Pa": math.nan, "tan_phi": math.nan, "phi_deg": math.nan, "c_se_Pa": math.nan,
                "phi_se_deg": math.nan, "r2": math.nan, "n": int(n)}
    A = np.column_stack([np.ones(n), sigma])
    coef, *_ = np.linalg.lstsq(A, tau, rcond=None)
    r = tau - A @ coef
    if n > 2:
        s2 = float(r @ r) / (n - 2)
        cov = s2 * np.linalg.inv(A.T @ A)
        se_c, se_b = math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])
    else:
        se_c = se_b = math.nan
    b = float(coef[1])
    ss = float(((tau - tau.mean()) ** 2).sum())
    return {"c_Pa": float(coef[0]), "tan_phi": b, "phi_deg": math.degrees(math.atan(b)),
            "c_se_Pa": se_c, "phi_se_deg": math.degrees(se_b / (1.0 + b * b)),
            "r2": 1.0 - float(r @ r) / ss if ss > 0 else math.nan, "n": int(n)}


class BoxHalf:
    """Kinematic box half: v_x = V·ramp(t), v_y = 0 (and v_z = 0 on ``base``) on its node set.

    ramp(t) = clip((t − t0)/rise, 0, 1) once ``start(t0)`` has been called, 0 before (held).
    """

    name = "box_half"

    def __init__(self, ids, base, speed: float, rise: float, name: str):
        self.ids = np.ascontiguousarray(ids, np.int64)
        self.base = np.ascontiguousarray(base, np.int64)
        self.speed, self.rise, self.t0, self.name = float(speed), float(rise), None, name

    def start(self, t0: float) -> None:
        self.t0 = float(t0)

    def vx(self, t: float) -> float:
        if self.t0 is None:
            return 0.0
        return self.speed * min(1.0, max(0.0, (t - self.t0) / self.rise)) if self.rise > 0 else self.speed

    def displacement(self, t: float) -> float:
        """∫ v_x dt from t0 (exact for the linear ramp)."""
        if self.t0 is None or t <= self.t0:
            return 0.0
        s = t - self.t0
        if s <= self.rise:
            return 0.5 * self.speed * s * s / self.rise
        return self.speed * (s - 0.5 * self.rise)

    def apply(self, state, v, t_half):
        v[self.ids, 0] = self.vx(t_half)
        v[self.ids, 1] = 0.0
        v[self.base, 2] = 0.0


class SmoothWall:
    """Frictionless rigid wall on the rim particles of a box half: the normal velocity relative to the
    box vanishes, v ← v − ((v − v_box)·n) n, n the outward radial unit normal of the reference
    position, v_box = (V(t), 0, 0) of ``box`` (None: a fixed box); tangential (and vertical) motion
    is free. Bilateral (the soil cannot separate from the wall)."""

    def __init__(self, ids, X, box: "BoxHalf | None", name: str):
        self.ids = np.ascontiguousarray(ids, np.int64)
        n = np.array(X[self.ids], float)
        n[:, 2] = 0.0
        self.n = n / np.linalg.norm(n, axis=1)[:, None]
        self.box, self.name = box, name

    def apply(self, state, v, t_half):
        vb = self.box.vx(t_half) if self.box is not None else 0.0
        w = v[self.ids]
        vn = (w[:, 0] - vb) * self.n[:, 0] + w[:, 1] * self.n[:, 1]
        v[self.ids, 0] = w[:, 0] - vn * self.n[:, 0]
        v[self.ids, 1] = w[:, 1] - vn * self.n[:, 1]


@dataclass
class Specimen:
    """Model, providers and node sets of one direct shear run (built by :func:`build`)."""

    model: object
    spg: object
    providers: list
    constraints: list
    lower: BoxHalf
    upper_ids: np.ndarray
    plate: object
    load: object
    area: float
    info: dict
    gap: BoxHalf | None = None


def build(cfg: Config, sigma_n: float) -> Specimen:
    """Mesh, SPG part, box halves, plate and load for normal stress ``sigma_n`` (Pa)."""
    from spgfem.model import Model
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGOptions, SPGPart

    R, H = 0.5 * cfg.diameter, cfg.height
    X, cells, sets, _ = common.cylinder_hex_mesh(R, H, cfg.n_across, cfg.n_z)
    card = cfg.material()
    model = Model.from_arrays(X, {"soil": dict(kind="spg", cell_type="hexahedron", cells=cells, material=card)})
    p = model.parts["soil"]
    opts = SPGOptions(dilation=cfg.dilation, stabilization_eta=cfg.stabilization_eta,
                      kernel_update=cfg.kernel_update, update_interval=cfg.update_interval)
    spg = SPGPart(model.X, p.node_ids, p.cells, p.cell_type, p.material, options=opts, name="soil")
    z = model.X[:, 2]
    tol = 1e-9 * H
    side, top, bottom = sets["side"], sets["top"], sets["bottom"]
    lower_side = side[z[side] < 0.5 * H - tol]
    upper_side = side[(z[side] > 0.5 * H + tol) & (z[side] < H - tol)]
    lower_ids = np.union1d(lower_side, bottom)
    area = float(spg.V_init.sum()) / H
    rise = 0.05 * cfg.shear_displacement / cfg.speed
    gap = np.setdiff1d(side, np.union1d(np.union1d(lower_side, upper_side), top))
    plate = common.RigidPlateZ(top, fixed_xy=True, name="loading_plate")
    load = common.PlateLoad(top, area, sigma_n, rise_time=1.0, name="normal_load")
    if cfg.walls == "rough":
        lower = BoxHalf(lower_ids, bottom, cfg.speed, rise, "lower_box")
        cons = [lower, FixedComponents(upper_side, (0, 1), name="upper_box"), plate]
    else:  # smooth walls: the base drags, the walls push normal to themselves only
        lower = BoxHalf(bottom, bottom, cfg.speed, rise, "lower_box_base")
        wall_lo = np.setdiff1d(lower_side, bottom)
        cons = [lower, SmoothWall(wall_lo, model.X, lower, "lower_box_wall"),
                SmoothWall(upper_side, model.X, None, "upper_box_wall"), plate]
    gap_half = None
    if gap.size:
        # rim particles on the split plane (n_z even): they move at half the box speed (x, y held)
        gap_half = BoxHalf(gap, np.empty(0, np.int64), 0.5 * cfg.speed, rise, "gap_rim")
        cons.insert(1, gap_half)
    info = {"particles": int(p.node_ids.size), "area_m2": area, "nominal_area_m2": math.pi * R * R,
            "lower_box_nodes": int(lower_ids.size), "upper_box_nodes": int(upper_side.size + top.size),
            "gap_nodes": int(side.size - lower_side.size - upper_side.size - np.intersect1d(side, top).size)}
    return Specimen(model, spg, [spg, load], cons, lower, np.union1d(upper_side, top), plate, load, area, info,
                    gap_half)


def _wave_speeds(spg) -> tuple[float, float]:
    return math.sqrt(spg.C / spg.rho), math.sqrt(spg.G_shear / spg.rho)


def run_one(cfg: Config, sigma_n: float, out_dir: Path | None, progress: bool = True) -> dict:
    """One normal load: consolidation, then shear. Returns the curve and the run's numbers."""
    from spgfem.integrator import Simulation, new_state
    from spgfem.output import RunOutput

    sp = build(cfg, sigma_n)
    c_p, c_s = _wave_speeds(sp.spg)
    H = cfg.height
    omega1 = math.pi * c_s / (2.0 * H)
    alpha_c = omega1 if cfg.damping is None else float(cfg.damping)
    alpha_s = alpha_c / 20.0
    t_c = cfg.consolidation_time if cfg.consolidation_time is not None else 40.0 * H / c_s
    sp.load.rise_time = t_c
    state = new_state(sp.model.X)
    sim = Simulation(state, sp.providers, sp.constraints, tssfac=cfg.tssfac, damping=alpha_c)
    upper = sp.upper_ids
    f_spg = sim.f_k[0]
    top = sp.plate.node_ids
    rec = {"shear_displacement": [], "shear_stress": [], "plate_dz": [], "time": [], "band_shear_stress": [],
           "band_normal_stress": []}
    # diagnostic: volume-weighted mean particle stress of the layer(s) next to the split plane
    zl = sp.spg.X0[:, 2]
    hz = H / cfg.n_z
    band = np.flatnonzero(np.abs(zl - 0.5 * H) <= 0.5 * hz + 1e-9 * H)
    wb = sp.spg.V_init[band] / sp.spg.V_init[band].sum()

    gap_ids = sp.gap.ids if sp.gap is not None else np.empty(0, np.int64)

    def shear_force():
        # the soil's x force on the held upper box, plus half of that on the split-plane rim
        return float(f_spg[upper, 0].sum()) + 0.5 * float(f_spg[gap_ids, 0].sum())

    def measure(s):
        t = s.state.t
        rec["time"].append(t)
        rec["shear_displacement"].append(sp.lower.displacement(t))
        rec["shear_stress"].append(shear_force() / sp.area)
        rec["plate_dz"].append(float(s.state.u[top, 2].mean()))
        rec["band_shear_stress"].append(-float(wb @ sp.spg.stress[band, 5]))
        rec["band_normal_stress"].append(-float(wb @ sp.spg.stress[band, 2]))

    out = None
    if out_dir is not None:
        out = RunOutput(out_dir, sp.model, sp.providers, inputs={"normal_stress_Pa": sigma_n}, vtu=cfg.vtu,
                        history_name="history.csv")
    desc = f"{NAME} {sigma_n / KPA:g} kPa"
    t_wall = time.perf_counter()
    # phase 1: consolidation (load ramp + hold), no output of the curve
    st1 = common.run_simulation(sim, 2.0 * t_c, out=None, progress=progress, desc=desc + " consolidation")
    settle = float(state.u[top, 2].mean())
    # phase 2: shear
    sim.damping = alpha_s
    t0 = state.t
    sp.lower.start(t0)
    if sp.gap is not None:
        sp.gap.start(t0)
    t_shear = cfg.shear_displacement / cfg.speed + 0.5 * sp.lower.rise
    interval = t_shear / cfg.n_output
    st2 = common.run_simulation(sim, t0 + t_shear, out=out, measure=measure, interval=interval,
                                progress=progress, desc=desc + " shear", vtu_every=cfg.vtu_every,
                                postfix=lambda s: f"τ {shear_force() / sp.area / KPA:6.1f} kPa")
    wall = time.perf_counter() - t_wall
    qs = {}
    if out is not None:
        out.history.close()
        qs = common.quasi_static_check(Path(out_dir) / "history.csv")
    arr = {k: np.asarray(v) for k, v in rec.items()}
    k = int(np.argmax(arr["shear_stress"]))
    kb = int(np.argmax(arr["band_shear_stress"]))
    return {"normal_stress_Pa": sigma_n, "curve": arr, "peak_shear_stress_Pa": float(arr["shear_stress"][k]),
            "band_peak_shear_stress_Pa": float(arr["band_shear_stress"][kb]),
            "band_normal_stress_at_peak_Pa": float(arr["band_normal_stress"][kb]),
            "peak_displacement_m": float(arr["shear_displacement"][k]),
            "final_shear_stress_Pa": float(arr["shear_stress"][-1]),
            "consolidation_settlement_m": settle, "final_plate_dz_m": float(arr["plate_dz"][-1]),
            "steps": int(state.step), "dt_s": float(sim.dt), "wall_time_s": wall,
            "status": st1 if st1 != "completed" else st2,
            "damping_consolidation_per_s": alpha_c, "damping_shear_per_s": alpha_s,
            "consolidation_time_s": t_c, "quasi_static": qs,
            "energy_balance_error": float(sim.energies.balance_error()),
            "speed_over_shear_wave_speed": cfg.speed / c_s, "counts": common.counts(sp.model),
            "specimen": sp.info}


def run(cfg: Config, out_dir, progress: bool = True) -> dict:
    """Run the box at every normal stress; write direct_shear.csv/.png, summary.json and one
    VTU/PVD series per load (``sigma_<kPa>kPa/``); return the summary."""
    cfg.validate()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t_wall = time.perf_counter()
    runs = []

    def write(status):
        return _write(cfg, out_dir, runs, status, time.perf_counter() - t_wall)

    try:
        for s in cfg.normal_stresses:
            sub = out_dir / f"sigma_{s / KPA:g}kPa"
            runs.append(run_one(cfg, s, sub, progress=progress))
    except KeyboardInterrupt:
        if runs:
            write("interrupted")
        raise
    return write("completed" if all(r["status"] == "completed" for r in runs) else "stopped")


def _write(cfg: Config, out_dir: Path, runs: list, status: str, wall: float) -> dict:
    cols = {}
    ref = max(runs, key=lambda r: r["curve"]["shear_displacement"].size)
    cols["shear_displacement_m"] = ref["curve"]["shear_displacement"]
    ys, labels = [], {}
    for r in runs:
        key = f"tau_{r['normal_stress_Pa'] / KPA:g}kPa_Pa"
        cols[key] = r["curve"]["shear_stress"]
        ys.append(key)
        labels[key] = f"σn = {r['normal_stress_Pa'] / KPA:g} kPa"
    for r in runs:
        cols[f"plate_dz_{r['normal_stress_Pa'] / KPA:g}kPa_m"] = r["curve"]["plate_dz"]
    for r in runs:
        cols[f"band_tau_{r['normal_stress_Pa'] / KPA:g}kPa_Pa"] = r["curve"]["band_shear_stress"]
    sig = np.array([r["normal_stress_Pa"] for r in runs])
    peaks = np.array([r["peak_shear_stress_Pa"] for r in runs])
    fit = fit_mohr_coulomb(sig, peaks)
    band_fit = fit_mohr_coulomb(sig, np.array([r["band_peak_shear_stress_Pa"] for r in runs]))
    card = cfg.material()
    exp = expected_strength(card)
    ref_lines = []
    if exp:
        ref_lines = [(exp["c_Pa"] + s * math.tan(exp["phi_rad"]), f"c* + σn tanφ* ({s / KPA:g} kPa)") for s in sig]

    def mc_panel(fig, ax):
        fig.set_size_inches(11, 4.5)
        ax.set_position([0.07, 0.12, 0.42, 0.8])
        ax2 = fig.add_axes([0.57, 0.12, 0.4, 0.8])
        ax2.plot(sig / KPA, peaks / KPA, "o", label="peak τ (spgfem)")
        ss = np.linspace(0, sig.max() * 1.1, 20)
        if math.isfinite(fit["c_Pa"]):
            ax2.plot(ss / KPA, (fit["c_Pa"] + ss * fit["tan_phi"]) / KPA, "-",
                     label=f"fit: c = {fit['c_Pa'] / KPA:.2f} kPa, φ = {fit['phi_deg']:.2f}°")
        if exp:
            ax2.plot(ss / KPA, (exp["c_Pa"] + ss * math.tan(exp["phi_rad"])) / KPA, "k--",
                     label=f"card: c* = {exp['c_Pa'] / KPA:.2f} kPa, φ* = {exp['phi_deg']:.2f}°")
        ax2.set_xlabel("normal stress σn (kPa)")
        ax2.set_ylabel("peak shear stress τ (kPa)")
        ax2.grid(alpha=0.3)
        ax2.legend(fontsize=8)

    results = {"c_Pa": fit["c_Pa"], "phi_deg": fit["phi_deg"], "c_se_Pa": fit["c_se_Pa"],
               "phi_se_deg": fit["phi_se_deg"], "fit_r2": fit["r2"]}
    for r in runs:
        results[f"peak_tau_{r['normal_stress_Pa'] / KPA:g}kPa_Pa"] = r["peak_shear_stress_Pa"]
    per_load = [{k: v for k, v in r.items() if k != "curve"} for r in runs]
    qs_ok = all(bool(r["quasi_static"].get("passed", False)) for r in runs) if all(r["quasi_static"] for r in runs) else None
    summary = {
        "status": status, "results": results, "fit": fit, "expected": exp, "per_load": per_load,
        "band_diagnostic": {"fit": band_fit, "what": "the same fit on the peak of the volume-weighted mean particle "
                            "stress −σ_zx of the particle layer(s) next to the split plane (not the box force)"},
        "config": dataclasses.asdict(cfg), "card": card,
        "counts": runs[0]["counts"], "steps": int(sum(r["steps"] for r in runs)),
        "quasi_static": {"verdict": qs_ok, "criterion": "max E_kin/E_int ≤ 0.05 over the loading phase "
                         "(spgfem.quasistatic), per load in per_load[*].quasi_static",
                         "loading_rate": {"v_real_m_s": REAL_SPEED, "v_sim_m_s": cfg.speed,
                                          "factor": cfg.speed / REAL_SPEED}},
        "peak_rss_bytes": common.peak_rss_bytes(),
        "outputs": [f"sigma_{r['normal_stress_Pa'] / KPA:g}kPa/fields.pvd" for r in runs] if cfg.vtu else [],
    }
    return common.write_outputs(out_dir, NAME, cols, summary, x="shear_displacement_m", y=ys,
                                xlabel="shear displacement (mm)", ylabel="shear stress τ (kPa)",
                                title=f"direct shear, D = {cfg.diameter / MM:g} mm, H = {cfg.height / MM:g} mm",
                                reference_lines=ref_lines, extra_plots=mc_panel, wall_time=wall,
                                scale=(1 / MM, 1 / KPA), labels=labels)


# ---------------------------------------------------------------------------------------------
def add_arguments(parser) -> None:
    d = Config()
    parser.add_argument("--normal-kpa", type=float, nargs="+", default=None,
                        help="normal stresses in kPa (default 50 100 200 300)")
    parser.add_argument("--diameter-mm", type=float, default=d.diameter / MM, help="ring diameter, mm (default 61.8)")
    parser.add_argument("--height-mm", type=float, default=d.height / MM, help="specimen height, mm (default 20)")
    parser.add_argument("--displacement-mm", type=float, default=d.shear_displacement / MM,
                        help="shear displacement of the lower box, mm (default 6)")
    parser.add_argument("--speed", type=float, default=d.speed, help="simulated shear speed, m/s (default 0.05)")
    parser.add_argument("--n-across", type=int, default=d.n_across, help="particle cells across the diameter (default 16)")
    parser.add_argument("--n-z", type=int, default=d.n_z,
                        help="particle cells over the height (default 5; odd: the split plane mid-cell)")
    parser.add_argument("--walls", default=d.walls, choices=["rough", "smooth"],
                        help="box walls: rough (rim particles move with the box) or smooth (normal only); default rough")
    parser.add_argument("--cohesion-kpa", type=float, default=None, help="card CVAL in kPa (default 10)")
    parser.add_argument("--phi-deg", type=float, default=None, help="card PHI in degrees (default 30)")
    parser.add_argument("--psi-deg", type=float, default=None, help="card PSI (dilatancy) in degrees (default 30)")
    parser.add_argument("--card", action="append", default=[], metavar="FIELD=VALUE",
                        help="any card field in SI units, e.g. --card GMOD=8e6 (repeatable)")


def parse_card_args(items, rig: str) -> dict:
    card = {}
    for it in items:
        if "=" not in it:
            raise UserError(f"{rig}: --card {it!r}: expected FIELD=VALUE")
        k, v = it.split("=", 1)
        try:
            card[k.strip()] = float(v) if k.strip() != "model" else v.strip()
        except ValueError:
            raise UserError(f"{rig}: --card {it!r}: {v!r} is not a number") from None
    return card


def config_from_args(args) -> Config:
    card = parse_card_args(args.card, NAME)
    if args.cohesion_kpa is not None:
        card["CVAL"] = args.cohesion_kpa * KPA
    if args.phi_deg is not None:
        card["PHI"] = math.radians(args.phi_deg)
    if args.psi_deg is not None:
        card["PSI"] = math.radians(args.psi_deg)
    kw = dict(diameter=args.diameter_mm * MM, height=args.height_mm * MM,
              shear_displacement=args.displacement_mm * MM, speed=args.speed, n_across=args.n_across,
              n_z=args.n_z, card=card, walls=args.walls)
    if args.normal_kpa is not None:
        kw["normal_stresses"] = tuple(s * KPA for s in args.normal_kpa)
    return Config(**kw).validate()


# ---------------------------------------------------------------------------------------------
RESPONSE_BASE = Config(normal_stresses=(50 * KPA, 100 * KPA, 200 * KPA), shear_displacement=3.0 * MM, vtu=False)
"""The configuration a calibration design point starts from (values override it): the default
resolution, three loads, 3 mm stroke (the curves reach their plateau by 1–2 mm)."""
RESPONSE_TINY = dataclasses.replace(RESPONSE_BASE, n_across=8, n_z=5, shear_displacement=2.0 * MM)
"""Used instead when the environment has SPGFEM_LAB_TINY=1 or SPGFEM_EXAMPLE_TINY=1 (tests, a
quick try of a study): 8 × 5 cells, 2 mm."""


def _tiny_env() -> bool:
    import os

    return os.environ.get("SPGFEM_LAB_TINY") == "1" or os.environ.get("SPGFEM_EXAMPLE_TINY") == "1"


def response(values: dict) -> dict:
    """Calibration response: ``values`` {``card.CVAL``, ``card.PHI``, ... or a Config field:
    value} → ``peak_tau_<σ>kPa`` (Pa) for each normal stress of the base config (50, 100,
    200 kPa unless ``normal_stresses`` is given), and the fitted ``c`` (Pa) and ``phi`` (rad).
    Runs without VTU, into a temporary directory; SPGFEM_LAB_TINY=1 in the environment uses
    :data:`RESPONSE_TINY`."""
    import tempfile

    base = RESPONSE_TINY if _tiny_env() else RESPONSE_BASE
    cfg = common.apply_values(base, values, NAME).validate()
    with tempfile.TemporaryDirectory(prefix="spgfem_direct_shear_") as d:
        s = run(cfg, d, progress=False)
    out = {f"peak_tau_{sg / KPA:g}kPa": s["results"][f"peak_tau_{sg / KPA:g}kPa_Pa"] for sg in cfg.normal_stresses}
    out["c"] = s["results"]["c_Pa"]
    out["phi"] = math.radians(s["results"]["phi_deg"])
    return out


response.parameters = ("card.CVAL", "card.PHI", "card.PSI", "card.GMOD", "card.RNU", "card.RO", "speed",
                       "shear_displacement", "n_across", "n_z", "normal_stresses")
response.responses = ("peak_tau_50kPa", "peak_tau_100kPa", "peak_tau_200kPa", "peak_tau_300kPa", "c", "phi")
