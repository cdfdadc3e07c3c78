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

* a deficit that grows with σ_n/G, part of it the box's and part the SPG rim's. The box: the FEM
  solution of this rig (hexahedra on the same grid, updated Lagrangian; converged: −1.37, −1.32,
  −1.45 % at 300 kPa on 16 × 5, 16 × 9, 24 × 7 cells) reads −0.04, −0.28, −0.78, −1.37 % of
  c + σ_n tanφ at 50, 100, 200, 300 kPa with the default card (G = 5 MPa), so its fit gives
  c = 10.70 kPa, φ = 29.57°: a soft specimen does not measure the card's c within 5 %. The SPG rim:
  the particle stress next to the split plane sits on the Mohr–Coulomb line (183.9 kPa for 183.2
  at 300 kPa), but the ring of rim particles (r > 0.95 R), where the box imposes its displacement jump
  across one particle spacing, carries a first Piola–Kirchhoff P_xz of 134 kPa for a Cauchy σ_xz of
  167 kPa. That extra deficit depends on the cell aspect ratio h_z/h_xy, not on the resolution:
  −3.4 % at 300 kPa on 16 × 5 cells, −3.6 % on 24 × 7, −2.4 % on 16 × 7, −2.05 % on 16 × 9,
  −1.88 % on 16 × 11, −2.97 % on 24 × 9; not removed by VCI integration, the spherical kernel,
  smooth walls or η = 0. The default grid's peaks are +1.6, −0.4, −1.9, −3.3 % of c + σ_n tanφ at
  50, 100, 200, 300 kPa. Fits with the default card: 16 × 5 cells c = 12.3 kPa, φ = 28.9°;
  16 × 9 c = 11.36 kPa, φ = 29.30°; 16 × 11 c = 11.20 kPa, φ = 29.37° (the peaks within 0.6 % of the
  FEM's). With G = 50 MPa and η = 0: c = 10.33 kPa, φ = 29.93° (verification LAB_direct_shear).
  The summary's ``band_diagnostic`` gives the fit of the particle stress next to the split plane
  beside the box fit;
* an offset ∝ η·G from the displacement-smoothing stabilisation: +2.5 kPa on every peak at
  η = 0.005, G = 50 MPa; +0.4 kPa at η = 0.0005; none at η = 0 (+0.25 kPa expected at the default
  η = 0.005, G = 5 MPa).

Loading rate: the real test shears at 1 mm/min (root-reinforced-soil-PFC2D, §2.2.1); the rig's
default V = 50 mm/s is loading-rate scaling (the card has no rate dependence), checked by the
quasi-static criterion of :mod:`spgfem.quasistatic` (max E_kin/E_int ≤ 0.05 over the loading phase)
and V/c_s (c_s the shear wave speed) in the summary.

Embedded roots (``roots`` ≥ 1; issue #9 item 1: "optional embedded roots (count, diameter,
orientation, material) crossing the shear plane"). ``roots = 0`` is the rig above, unchanged (same
structured hex mesh, same numbers). With roots:

* geometry: straight cylindrical roots (:class:`geometry.fibrous_roots.StraightRoot`) through the
  points ``root_positions`` of the split plane (default: evenly on the circle r = R/2, the first at
  +x), inclined by ``root_inclination`` from the vertical in the x–z plane, direction
  (−sin θ, 0, cos θ): θ > 0 puts the top end towards −x, the orientation the shear (lower box
  to +x) stretches. Every root spans the FULL height: its end faces lie on the top face (held by
  the loading plate) and the bottom face (moved with the lower box). This represents roots much
  longer than the specimen that cannot pull out — the Wu–Waldron assumption — and is what the
  references below assume; the real test has roots anchored by the soil beyond the box instead;
* refused (UserError naming the field, the value and the allowed range): a root that would leave
  the specimen through the side — too inclined, too close to the rim, i.e. longer than the box
  allows (its elliptical end faces must keep :data:`RIM_CLEARANCE` from the ring; the message gives
  the largest admissible inclination for its position), roots closer than :data:`ROOT_GAP`, a
  diameter ≤ 0 or > R/2, a count that does not match the diameters/inclinations/positions;
* mesh: :func:`geometry.fibrous_roots.mesh_cylinder_with_roots` (gmsh, the roots clipped to the
  specimen and fragmented with it, conformal: soil and roots SHARE the interface nodes), soil
  spacing ``soil_size`` (4 mm, about the hex rig's 3.9 mm), root element size ``root_size_factor``
  × radius (1: about one element across a root). A tetrahedral mesh inscribed in a cylinder has
  a section 12–13 % below πd²/4 at this size, and the root's strength with it; by default
  (``preserve_root_volume``) each root's radius is scaled (by 1.059–1.061 at the defaults, three
  meshings) until its meshed volume is within 1 % of the nominal cylinder's (the section at the
  split plane is reported as ``root_meshed_area_m2``). The soil tetrahedra's nodes are SPG
  particles with the hex rig's SPG options; the roots are FEM tetrahedra (card ``root_card_name``,
  default ``maize_root_level_8``: isotropic plastic, SIGY = 14.3 MPa, E ≈ 580 MPa; erosion at
  MXEPS = ``failure_strain``, as :mod:`spgfem.lab.composite_box`). The box halves, the plate and
  the load act on the same node sets as above (the root end faces belong to the top and bottom
  sets); the shear force adds the roots' x force on the upper box to the soil's;
* time step: mass scaling where needed (conventional, IMSCL = 0) (:func:`spgfem.shear._mass_scaling`) to ``dt_target`` (default
  the median soil particle step, 1.32e-5 s after TSSFAC at the defaults); the small stiff root
  tetrahedra get the added mass (+156 % of the model's mass at the defaults, 98 % of it on the root
  nodes — 180× their own mass —, +2.6 % on the soil-only particles); the quasi-static check stays
  far below its limit (KE/IE ≤ 0.005 measured);
* control (``control = True``): the same mesh, the same node numbering and mass scaling, the root
  tetrahedra given to the soil, so that the gain is the roots' and not a change of resolution.
  :func:`run` runs each load with roots and then as control (``run_control``); its median particle
  step differs by < 1 % (11 738 vs 11 845 steps at the defaults);
* measured per load: peak τ with roots and of the control, the gain Δτ = τ_roots − τ_control and
  the references Δτ_WW = 1.2 ΣT_r/A (all roots break together) and the fibre bundle
  Δτ_FBM = 1.2 max_k k T_(k)/A (T_(1) ≥ T_(2) ≥ …; :func:`spgfem.lab.composite_box.reinforcement_estimates`),
  T_r = SIGY·A_r with the nominal section; the force each root carries across the split plane
  (volume-weighted traction σ·e_z of its elements crossing z = H/2 times its meshed horizontal
  section; |F|/T_r is the mobilisation), the roots' direct share of τ (their x force on the upper
  box), the share of the plate load they carry (> 0: compressed, holding the plate up; < 0: in
  tension, pulling it down onto the soil), eroded root elements, the added mass. The CLI defaults
  to 100 and 200 kPa with roots (:data:`ROOT_NORMAL_STRESSES`: four runs, 416 s measured).

Measured with roots, inscribed root mesh (``preserve_root_volume = False``, the state before
2026-12-15; defaults otherwise: 4 vertical roots d = 1.0/1.5/2.0/2.5 mm on r = R/2, 3206 particles,
2121 root tetrahedra, 11 738 steps a run; ΣT_r = 151.6 N, Δτ_FBM = 36.13 kPa, Δτ_WW = 60.96 kPa):

====== ============ ============ ========== ============ ================================
σ_n    τ_peak roots τ_peak ctrl  gain Δτ    Δτ/Δτ_WW     roots at the peak
====== ============ ============ ========== ============ ================================
100    99.76 kPa    70.51 kPa    29.25 kPa  0.48         |F|/T_r 1.10/0.71/0.87/0.90, −0.39 σ_n·A
200    151.22 kPa   121.96 kPa   29.25 kPa  0.48         |F|/T_r 1.06/0.73/0.87/0.90, −0.19 σ_n·A
====== ============ ============ ========== ============ ================================

With the root volume preserved (the default now; 2359 root tetrahedra, 12 068 steps), 100 kPa:
τ_peak 105.71 vs 71.57 kPa → Δτ = 34.14 kPa = 0.945 Δτ_FBM (|F|/T_r 0.81/0.95/0.96/0.97,
−0.44 σ_n·A), still below the bracket. Without dilatancy (card PSI = 0) and a 12 mm stroke —
the conditions of the references, which ``LAB_direct_shear_roots`` uses — Δτ = 38.96 kPa =
1.08 Δτ_FBM = 0.64 Δτ_WW, inside it (rooted peak at 8.76 mm; |F|/T_r 0.84/0.75/0.78/0.76).

The inscribed-mesh gain falls BELOW the fibre-bundle estimate (0.81 Δτ_FBM), at both loads, by the
same amount. Why (measured, not tuned): (1) the roots reach yield, |F| ≈ SIGY × their meshed section (the
mobilisation 0.87–0.90 of the nominal T_r is the meshed/nominal area ratio 0.87–0.88), all
together — there is no one-by-one breaking before the peak (ductile roots; elements erode only
after the peak, 55–59 by 6 mm, when τ falls back to the control); (2) the roots are pulled along
their length rather than rotated across the shear zone: the dilatant soil (ψ = 30°) lifts the plate
by 2.7 mm (14 % of H) and the roots, tied to the plate and the base, act as vertical ties — the
force across the split plane is 130 N vertical and 26 N horizontal (β = atan(F_x/F_z) ≈ 11°), so
the Wu–Waldron orientation factor sin β + cos β tan φ ≈ 0.76, not the 1.2 both references
assume. The gain splits accordingly into the roots' direct share of τ (7.7 kPa at 100 kPa) and
the friction of the extra normal stress they put on the soil (the plate load share −0.386 → +38.6
kPa on the soil, × tan 30° = 22.3 kPa): 30.0 kPa for the 29.25 measured. Δτ ≈ 0.58 ΣT_r/A
whatever σ_n, since the roots' tension is capped by yield. (3) During consolidation the stiff roots
(E ≈ 580 MPa vs 13 MPa) carry 12 % of the plate load in compression (they do not buckle: the soil
holds them), which lowers the soil's normal stress until the shear reverses it.

The orientation check (measured, 100 kPa, 4 mm stroke): the same roots inclined by 30° in the
direction the shear stretches (``root_inclination = 30°``; 3460 particles, 2400 root tetrahedra)
carry their force across the plane at β ≈ 33° (F_x/F_z = 70/106 N), |F|/T_r = 0.82–0.85, the
direct root share of τ rises to 23.2 kPa, and the gain is 38.97 kPa = 1.08 Δτ_FBM = 0.64 Δτ_WW:
inside the bracket. The vertical-root default is the unfavourable case for the 1.2 factor.
Resolution (band thickness) is not the cause: soil_size = 3 mm (4316 particles, 2146 root
tetrahedra, added mass +332 %: the median particle step is larger there) gives 30.61 kPa at
100 kPa (4 mm stroke; 0.85 Δτ_FBM, +4.6 % on 4 mm). A finer root (root_size_factor = 0.5: meshed
section 97 % of πd²/4) was not run: 8404 particles, 14 373 root tetrahedra and a 3× smaller step,
about 15 min a run on this machine.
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
DEFAULT_ROOT_DIAMETERS = (1.0 * MM, 1.5 * MM, 2.0 * MM, 2.5 * MM)
"""Distinct diameters, so that the fibre-bundle estimate lies below Wu–Waldron."""
ROOT_NORMAL_STRESSES = (100 * KPA, 200 * KPA)
"""The CLI's normal loads when roots are given and --normal-kpa is not (each load runs twice)."""
RIM_CLEARANCE = 0.5 * MM
"""The least gap between a root's surface (its elliptical end faces) and the ring wall."""
ROOT_GAP = 0.5 * MM
"""The least surface-to-surface gap between two roots."""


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
    roots : number of embedded roots (0: no roots, the structured hex rig above, unchanged).
    root_diameters : one diameter per root, m (one value: all roots); default 1.0, 1.5, 2.0, 2.5 mm.
    root_inclination : angle from the vertical in the x–z plane, rad, one for all roots or one per
        root; positive: the top end lies towards −x, so that the shear (lower box to +x) stretches it.
    root_positions : ((x, y), ...) where each root axis crosses the split plane, m (None: evenly on
        the circle of radius R/2, the first at +x).
    root_card_name, root_card, failure_strain : the roots' library card, overrides and erosion MXEPS.
    soil_size, root_size_factor, growth : tetrahedral mesh sizes with roots (soil spacing, m; root
        element size / root radius; size increase per metre away from a root); n_across and n_z are
        not used with roots, and the band diagnostic takes the particles within ±soil_size/2 of the
        split plane.
    preserve_root_volume : mesh each root with its nominal volume (radius scaled until the meshed
        volume is within 1 % of π d²/4 · length; :func:`geometry.fibrous_roots._mesh_fragment`),
        default True; False: the inscribed mesh, 12–13 % below.
    dt_target : time step after mass scaling, s (None: the median soil particle step).
    control : the rooted mesh with the root tetrahedra given to the soil (no roots; the reference
        of the root gain). run_control : :func:`run` runs the control after each rooted load.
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
    roots: int = 0
    root_diameters: tuple = DEFAULT_ROOT_DIAMETERS
    root_inclination: float | tuple = 0.0
    root_positions: tuple | None = None
    root_card_name: str = "maize_root_level_8"
    root_card: dict = field(default_factory=dict)
    failure_strain: float = 0.5
    soil_size: float = 4.0 * MM
    root_size_factor: float = 1.0
    preserve_root_volume: bool = True
    growth: float = 0.5
    dt_target: float | None = None
    control: bool = False
    run_control: bool = True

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
        self._validate_roots()
        return self

    def _per_root(self, name: str, value) -> tuple:
        vals = tuple(float(v) for v in np.atleast_1d(np.asarray(value, dtype=float)))
        if len(vals) == 1:
            vals = vals * int(self.roots)
        if len(vals) != self.roots:
            raise UserError(f"{NAME}: {name} has {len(vals)} values for roots = {self.roots} "
                            f"(give one per root, or one for all)")
        return vals

    def _validate_roots(self) -> None:
        from geometry.fibrous_roots import _segment_distance, cylinder_exit_radius

        if int(self.roots) != self.roots or not 0 <= self.roots <= 50:
            raise UserError(f"{NAME}: roots = {self.roots!r} is outside the allowed range [0, 50] (integer)")
        self.roots = int(self.roots)
        if self.roots == 0:
            if self.control:
                raise UserError(f"{NAME}: control = True needs roots ≥ 1 (the control is the rooted mesh without roots)")
            return
        R, H = 0.5 * self.diameter, self.height
        chk = common.check
        self.root_diameters = self._per_root("root_diameters", self.root_diameters)
        for d in self.root_diameters:
            chk(NAME, "root_diameters", d, 0, 0.5 * R, unit="m", why="a root diameter must be > 0 and ≤ R/2")
        self.root_inclination = self._per_root("root_inclination", self.root_inclination)
        for a in self.root_inclination:
            chk(NAME, "root_inclination", a, -0.5 * math.pi, 0.5 * math.pi, unit="rad",
                why="from the vertical; the root must cross the split plane")
        if self.root_positions is not None:
            pos = np.asarray(self.root_positions, dtype=float)
            if pos.shape != (self.roots, 2):
                raise UserError(f"{NAME}: root_positions has shape {pos.shape} for roots = {self.roots} "
                                f"(give one (x, y) pair per root, m)")
            self.root_positions = tuple((float(x), float(y)) for x, y in pos)
        chk(NAME, "soil_size", self.soil_size, 0, self.height, unit="m", why="at most the specimen height")
        chk(NAME, "root_size_factor", self.root_size_factor, 0, 2.0)
        chk(NAME, "growth", self.growth, 0, 10.0)
        chk(NAME, "failure_strain", self.failure_strain, 0, 10.0)
        if self.dt_target is not None:
            chk(NAME, "dt_target", self.dt_target, 0, 1e-2, unit="s")
        from .root_tension import root_card

        root_card(self.root_card_name, self.root_card, self.failure_strain)
        roots = root_geometry(self)
        lim = R - RIM_CLEARANCE
        for i, r in enumerate(roots):
            reach = cylinder_exit_radius(r, 0.0, H)
            if reach > lim:
                th = self.root_inclination[i]
                p = root_crossing_points(self)[i]
                tmax = _max_inclination(p, r.diameter, H, lim, th)
                raise UserError(
                    f"{NAME}: root {i} (d = {r.diameter / MM:g} mm through ({p[0] / MM:.4g}, {p[1] / MM:.4g}) mm on the "
                    f"split plane) is longer than the box allows: root_inclination = {math.degrees(th):.4g}° makes it "
                    f"L = H/cos θ = {r.length / MM:.4g} mm long and it reaches r = {reach / MM:.4g} mm, beyond the ring "
                    f"(R − {RIM_CLEARANCE / MM:g} mm = {lim / MM:.4g} mm); allowed for this position and diameter: "
                    + (f"|root_inclination| ≤ {math.degrees(tmax):.3g}° (roots span the full height H = {H / MM:g} mm "
                       "and end on the top and bottom faces)" if tmax is not None else
                       "none: move it towards the axis (root_positions) or make it thinner (root_diameters)"))
        for i in range(len(roots)):
            for j in range(i):
                a, b = roots[i], roots[j]
                dist = _segment_distance(np.asarray(a.start), a.end, np.asarray(b.start), b.end)
                if dist < a.radius + b.radius + ROOT_GAP:
                    raise UserError(f"{NAME}: roots {j} and {i} are {1e3 * (dist - a.radius - b.radius):.3g} mm apart "
                                    f"(surface to surface); allowed: ≥ {ROOT_GAP / MM:g} mm (root_positions, "
                                    "root_inclination, root_diameters)")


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


def root_crossing_points(cfg: Config) -> list[tuple[float, float]]:
    """(x, y) where each root axis crosses the split plane z = H/2 (m)."""
    if cfg.root_positions is not None:
        return [tuple(p) for p in cfg.root_positions]
    rho = 0.25 * cfg.diameter
    return [(rho * math.cos(2 * math.pi * k / cfg.roots), rho * math.sin(2 * math.pi * k / cfg.roots))
            for k in range(cfg.roots)]


def root_geometry(cfg: Config) -> list:
    """The straight roots (:class:`geometry.fibrous_roots.StraightRoot`) spanning the specimen from
    z = 0 to z = H, through the crossing points, direction (−sin θ, 0, cos θ)."""
    from geometry.fibrous_roots import StraightRoot

    H = cfg.height
    out = []
    for (x, y), d, th in zip(root_crossing_points(cfg), cfg.root_diameters, cfg.root_inclination):
        a = np.array([-math.sin(th), 0.0, math.cos(th)])
        start = np.array([x, y, 0.5 * H]) - a * (0.5 * H / math.cos(th))
        out.append(StraightRoot(tuple(start.tolist()), tuple(a.tolist()), H / math.cos(th), float(d)))
    return out


def _max_inclination(p, d, H, lim, th) -> float | None:
    """The largest |θ| (same sign as ``th``) for which a root through ``p`` stays within r ≤ ``lim``."""
    from geometry.fibrous_roots import StraightRoot, cylinder_exit_radius

    def reach(t):
        a = np.array([-math.sin(t), 0.0, math.cos(t)])
        s = np.array([p[0], p[1], 0.5 * H]) - a * (0.5 * H / math.cos(t))
        return cylinder_exit_radius(StraightRoot(tuple(s), tuple(a), H / math.cos(t), d), 0.0, H)

    sgn = 1.0 if th >= 0 else -1.0
    if reach(0.0) > lim:
        return None
    lo, hi = 0.0, abs(th)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reach(sgn * mid) <= lim else (lo, mid)
    return lo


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
    root_part: object = None
    root_sections: list = field(default_factory=list)
    mass_scaling: object = None
    band_width: float | None = None


def _rooted_model(cfg: Config, card: dict):
    """Tetrahedral specimen with the roots (or, for ``cfg.control``, the same mesh all soil):
    (model, node sets side/top/bottom, root part cells per root, mesh quality)."""
    from geometry.fibrous_roots import mesh_cylinder_with_roots

    from spgfem.model import Model, locality_permutation, renumber

    from .root_tension import root_card

    t0 = time.perf_counter()
    mesh = mesh_cylinder_with_roots(0.5 * cfg.diameter, cfg.height, root_geometry(cfg), soil_size=cfg.soil_size,
                                    root_size_factor=cfg.root_size_factor, growth=cfg.growth,
                                    preserve_volume=cfg.preserve_root_volume)
    t_mesh = time.perf_counter() - t0
    if cfg.control:  # the root tetrahedra are soil: the same nodes, no roots
        parts = {"soil": dict(kind="spg", cell_type="tetra", cells=np.vstack([mesh.soil, mesh.roots]), material=card)}
    else:
        parts = {"soil": dict(kind="spg", cell_type="tetra", cells=mesh.soil, material=card),
                 "roots": dict(kind="fem", cell_type="tetra", cells=mesh.roots,
                               material=root_card(cfg.root_card_name, cfg.root_card, cfg.failure_strain))}
    # one node numbering for the rooted run and its control (from all cells)
    perm = locality_permutation(len(mesh.nodes), [np.vstack([mesh.soil, mesh.roots])])
    nodes, cellsets, sets, _, _ = renumber(mesh.nodes, {k: (v["cell_type"], v["cells"]) for k, v in parts.items()},
                                           node_sets={k: mesh.node_sets[k] for k in ("side", "top", "bottom")},
                                           perm=perm)
    for k, (_, conn) in cellsets.items():
        parts[k]["cells"] = conn
    model = Model.from_arrays(nodes, parts)
    info = {"mesh": mesh.quality, "mesh_seconds": t_mesh}
    return model, sets, mesh.root_of_cell, info


def _root_sections(cfg: Config, rootp, root_of) -> list:
    """Per root: the elements crossing the split plane z = H/2, their reference volumes and the
    root's horizontal section area (its meshed volume / H), for :func:`root_plane_forces`."""
    X0 = rootp.X
    zc = X0[rootp.cells][:, :, 2]
    h = 0.5 * cfg.height
    cross = (zc.min(axis=1) < h) & (zc.max(axis=1) > h)
    V0 = np.asarray(rootp.V0, float)
    out = []
    for i in range(cfg.roots):
        mine = root_of == i
        e = np.flatnonzero(mine & cross)
        out.append({"elements": e, "weights": V0[e] / V0[e].sum(), "section_m2": float(V0[mine].sum()) / cfg.height,
                    "meshed_area_m2": float(V0[mine].sum()) / cfg.height * math.cos(cfg.root_inclination[i])})
    return out


def root_plane_forces(rootp, sections) -> np.ndarray:
    """(n_roots, 3) force each root carries across the split plane, N: the volume-weighted mean
    traction σ·e_z of its elements crossing the plane times its horizontal section (z: tension > 0)."""
    st = rootp.element_stress()
    out = np.zeros((len(sections), 3))
    for i, sec in enumerate(sections):
        t = st[sec["elements"]][:, [5, 4, 2]]
        out[i] = sec["section_m2"] * (sec["weights"] @ t)
    return out


def box_wall_nodes(X, side, H: float) -> tuple[np.ndarray, np.ndarray]:
    """Rim nodes of the lower box (z < H/2) and of the upper box (H/2 < z < H, the top rim belongs to
    the plate) among the lateral-surface nodes ``side``; rim nodes on z = H/2 are neither."""
    z = X[side, 2]
    tol = 1e-9 * H
    return side[z < 0.5 * H - tol], side[(z > 0.5 * H + tol) & (z < H - tol)]


def build(cfg: Config, sigma_n: float) -> Specimen:
    """Mesh, SPG part, box halves, plate and load for normal stress ``sigma_n`` (Pa)."""
    from spgfem.model import Model
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGOptions, SPGPart

    R, H = 0.5 * cfg.diameter, cfg.height
    card = cfg.material()
    rooted = cfg.roots > 0
    if rooted:
        model, sets, root_of, mesh_info = _rooted_model(cfg, card)
    else:
        X, cells, sets, _ = common.cylinder_hex_mesh(R, H, cfg.n_across, cfg.n_z)
        model = Model.from_arrays(X, {"soil": dict(kind="spg", cell_type="hexahedron", cells=cells, material=card)})
    p = model.parts["soil"]
    opts = SPGOptions(dilation=cfg.dilation, stabilization_eta=cfg.stabilization_eta,
                      kernel_update=cfg.kernel_update, update_interval=cfg.update_interval)
    spg = SPGPart(model.X, p.node_ids, p.cells, p.cell_type, p.material, options=opts, name="soil")
    side, top, bottom = sets["side"], sets["top"], sets["bottom"]
    lower_side, upper_side = box_wall_nodes(model.X, side, H)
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
    sp = Specimen(model, spg, [spg, load], cons, lower, np.union1d(upper_side, top), plate, load, area, info,
                  gap_half)
    if rooted:
        _add_roots(cfg, sp, root_of, mesh_info)
    return sp


def _add_roots(cfg: Config, sp: Specimen, root_of, mesh_info) -> None:
    """FEM root part (unless control), mass scaling (conventional), the root counts and references."""
    from types import SimpleNamespace

    from spgfem.fem import FEMOptions, FEMPart
    from spgfem.shear import _mass_scaling

    from .composite_box import reinforcement_estimates
    from .root_tension import root_card

    model = sp.model
    if "roots" in model.parts:
        pr = model.parts["roots"]
        sp.root_part = FEMPart(model.X, pr.cells, pr.cell_type, pr.material, name="roots",
                               options=FEMOptions(on_inversion="erode"))
        sp.providers.append(sp.root_part)
        sp.root_sections = _root_sections(cfg, sp.root_part, root_of)
    mech = [q for q in sp.providers if q is not sp.load]
    sp.mass_scaling = _mass_scaling(SimpleNamespace(dt_target=cfg.dt_target, tssfac=cfg.tssfac), model, mech,
                                    {"inner_soil": sp.spg}, np.zeros(model.n_nodes, bool))
    sp.band_width = cfg.soil_size
    roots = root_geometry(cfg)
    sigy = float(root_card(cfg.root_card_name, cfg.root_card, cfg.failure_strain)["SIGY"])
    T_r = [sigy * r.area for r in roots]
    est = reinforcement_estimates(T_r)
    sp.info.update({"control": bool(cfg.control), "roots": [r.to_dict() for r in roots],
                    "root_breaking_forces_N": T_r, "root_SIGY_Pa": sigy,
                    "root_tets": int(len(root_of)), "root_elements_in_model": int(sp.root_part.n_el) if sp.root_part else 0,
                    "root_meshed_area_m2": [sec["meshed_area_m2"] for sec in sp.root_sections],
                    "root_nominal_area_m2": [r.area for r in roots],
                    "reference_gain_wu_waldron_Pa": est["wu_waldron_N"] / sp.area,
                    "reference_gain_fibre_bundle_Pa": est["fibre_bundle_N"] / sp.area,
                    "reference_estimates_N": est, "mass_scaling": sp.mass_scaling.summary(), **mesh_info})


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
    if sp.mass_scaling is None:
        sim = Simulation(state, sp.providers, sp.constraints, tssfac=cfg.tssfac, damping=alpha_c)
    else:
        sim = Simulation(state, sp.providers, sp.constraints, damping=alpha_c, **sp.mass_scaling.simulation_kwargs())
    upper = sp.upper_ids
    f_spg = sim.f_k[0]
    f_root = sim.f_k[sp.providers.index(sp.root_part)] if sp.root_part is not None else None
    top = sp.plate.node_ids
    rec = {"shear_displacement": [], "shear_stress": [], "plate_dz": [], "time": [], "band_shear_stress": [],
           "band_normal_stress": []}
    if sp.root_part is not None:
        rec.update({"root_shear_stress": [], "root_plate_load_share": [], "root_plane_force": [], "eroded": []})
    # diagnostic: volume-weighted mean particle stress of the layer(s) next to the split plane
    zl = sp.spg.X0[:, 2]
    hz = H / cfg.n_z if sp.band_width is None else sp.band_width
    band = np.flatnonzero(np.abs(zl - 0.5 * H) <= 0.5 * hz + 1e-9 * H)
    wb = sp.spg.V_init[band] / sp.spg.V_init[band].sum()

    gap_ids = sp.gap.ids if sp.gap is not None else np.empty(0, np.int64)

    def shear_force():
        # the soil's (and the roots') x force on the held upper box, plus half of that on the split-plane rim
        f = float(f_spg[upper, 0].sum()) + 0.5 * float(f_spg[gap_ids, 0].sum())
        return f if f_root is None else f + float(f_root[upper, 0].sum())

    def measure(s):
        t = s.state.t
        rec["time"].append(t)
        rec["shear_displacement"].append(sp.lower.displacement(t))
        rec["shear_stress"].append(shear_force() / sp.area)
        rec["plate_dz"].append(float(s.state.u[top, 2].mean()))
        rec["band_shear_stress"].append(-float(wb @ sp.spg.stress[band, 5]))
        rec["band_normal_stress"].append(-float(wb @ sp.spg.stress[band, 2]))
        if f_root is not None:
            rec["root_shear_stress"].append(float(f_root[upper, 0].sum()) / sp.area)
            rec["root_plate_load_share"].append(float(f_root[top, 2].sum()) / (sigma_n * sp.area))
            rec["root_plane_force"].append(root_plane_forces(sp.root_part, sp.root_sections))
            rec["eroded"].append(sp.root_part.n_eroded)

    out = None
    if out_dir is not None:
        out = RunOutput(out_dir, sp.model, sp.providers, inputs={"normal_stress_Pa": sigma_n}, vtu=cfg.vtu,
                        history_name="history.csv")
    desc = f"{NAME} {sigma_n / KPA:g} kPa"
    t_wall = time.perf_counter()
    # phase 1: consolidation (load ramp + hold), no output of the curve
    if cfg.roots:
        desc += " control" if cfg.control else " roots"
    st1 = common.run_simulation(sim, 2.0 * t_c, out=None, progress=progress, desc=desc + " consolidation")
    settle = float(state.u[top, 2].mean())
    # share of the plate load the roots carry (> 0: compressed roots hold the plate up; < 0: they pull it down)
    consolidation_root_share = float(f_root[top, 2].sum()) / (sigma_n * sp.area) if f_root is not None else None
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
    extra = {}
    if cfg.roots:
        extra = {"control": bool(cfg.control), "mass_scaling": sp.mass_scaling.summary()}
    if f_root is not None:
        F = arr["root_plane_force"]                       # (samples, roots, 3)
        mag = np.linalg.norm(F, axis=2)
        T_r = np.asarray(sp.info["root_breaking_forces_N"])
        extra.update({
            "consolidation_root_load_share": consolidation_root_share,
            "root_shear_stress_at_peak_Pa": float(arr["root_shear_stress"][k]),
            "root_plate_load_share_at_peak": float(arr["root_plate_load_share"][k]),
            "root_plane_force_at_peak_N": F[k].tolist(),
            "root_plane_force_max_N": mag.max(axis=0).tolist(),
            "root_mobilisation_at_peak": (mag[k] / T_r).tolist(),
            "root_mobilisation_max": (mag.max(axis=0) / T_r).tolist(),
            "eroded_root_elements": int(sp.root_part.n_eroded)})
    return {**extra, "normal_stress_Pa": sigma_n, "curve": arr, "peak_shear_stress_Pa": float(arr["shear_stress"][k]),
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
    VTU/PVD series per load (``sigma_<kPa>kPa/``); return the summary. With roots and
    ``run_control``, each load also runs the control (``sigma_<kPa>kPa_control/``)."""
    cfg.validate()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t_wall = time.perf_counter()
    runs, controls = [], []
    with_control = cfg.roots > 0 and cfg.run_control and not cfg.control
    ccfg = dataclasses.replace(cfg, control=True) if with_control else None

    def write(status):
        n = min(len(runs), len(controls)) if with_control else len(runs)
        return _write(cfg, out_dir, runs[:n], status, time.perf_counter() - t_wall, controls[:n])

    try:
        for s in cfg.normal_stresses:
            sub = out_dir / f"sigma_{s / KPA:g}kPa"
            runs.append(run_one(cfg, s, sub, progress=progress))
            if with_control:
                controls.append(run_one(ccfg, s, out_dir / f"sigma_{s / KPA:g}kPa_control", progress=progress))
    except KeyboardInterrupt:
        if runs and (not with_control or controls):
            write("interrupted")
        raise
    ok = all(r["status"] == "completed" for r in runs + controls)
    return write("completed" if ok else "stopped")


def _root_reinforcement(cfg: Config, runs: list, controls: list) -> list:
    """Per load: peak τ with roots and of the control, the gain and the two reference gains."""
    out = []
    for r, c in zip(runs, controls):
        sp = r["specimen"]
        gain = r["peak_shear_stress_Pa"] - c["peak_shear_stress_Pa"]
        ww, fbm = sp["reference_gain_wu_waldron_Pa"], sp["reference_gain_fibre_bundle_Pa"]
        out.append({"normal_stress_Pa": r["normal_stress_Pa"], "peak_tau_roots_Pa": r["peak_shear_stress_Pa"],
                    "peak_tau_control_Pa": c["peak_shear_stress_Pa"], "gain_Pa": gain,
                    "reference_gain_wu_waldron_Pa": ww, "reference_gain_fibre_bundle_Pa": fbm,
                    "gain_over_wu_waldron": gain / ww, "gain_over_fibre_bundle": gain / fbm,
                    "within_bracket": bool(fbm <= gain <= ww),
                    "peak_displacement_roots_m": r["peak_displacement_m"],
                    "peak_displacement_control_m": c["peak_displacement_m"],
                    "root_shear_stress_at_peak_Pa": r.get("root_shear_stress_at_peak_Pa"),
                    "root_plate_load_share_at_peak": r.get("root_plate_load_share_at_peak"),
                    "consolidation_root_load_share": r.get("consolidation_root_load_share"),
                    "root_plane_force_at_peak_N": r.get("root_plane_force_at_peak_N"),
                    "root_mobilisation_at_peak": r.get("root_mobilisation_at_peak"),
                    "root_mobilisation_max": r.get("root_mobilisation_max"),
                    "eroded_root_elements": r.get("eroded_root_elements"),
                    "added_mass_fraction": r["mass_scaling"]["fraction"],
                    "steps_roots": r["steps"], "steps_control": c["steps"],
                    "wall_time_roots_s": r["wall_time_s"], "wall_time_control_s": c["wall_time_s"]})
    return out


def _write(cfg: Config, out_dir: Path, runs: list, status: str, wall: float, controls: list = ()) -> dict:
    cols = {}
    ref = max(runs, key=lambda r: r["curve"]["shear_displacement"].size)
    cols["shear_displacement_m"] = ref["curve"]["shear_displacement"]
    ys, labels = [], {}
    for r in runs:
        key = f"tau_{r['normal_stress_Pa'] / KPA:g}kPa_Pa"
        cols[key] = r["curve"]["shear_stress"]
        ys.append(key)
        labels[key] = f"σn = {r['normal_stress_Pa'] / KPA:g} kPa" + (f", {cfg.roots} roots" if cfg.roots else "")
    for r in controls:
        key = f"tau_{r['normal_stress_Pa'] / KPA:g}kPa_control_Pa"
        cols[key] = r["curve"]["shear_stress"]
        ys.append(key)
        labels[key] = f"σn = {r['normal_stress_Pa'] / KPA:g} kPa, control (no roots)"
    for r in runs:
        if "root_shear_stress" in r["curve"]:
            cols[f"root_tau_{r['normal_stress_Pa'] / KPA:g}kPa_Pa"] = r["curve"]["root_shear_stress"]
            F = np.linalg.norm(r["curve"]["root_plane_force"], axis=2)
            for i in range(F.shape[1]):
                cols[f"root_{i}_force_{r['normal_stress_Pa'] / KPA:g}kPa_N"] = F[:, i]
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
    reinf = _root_reinforcement(cfg, runs, controls) if controls else []
    if reinf:
        ref_lines = []  # drawn in mc_panel, in the colour of their load's curve

    def gain_lines(ax):
        for j, g in enumerate(reinf):
            lab = f"{g['normal_stress_Pa'] / KPA:g} kPa"
            for key, ls, name in (("reference_gain_fibre_bundle_Pa", ":", "FBM"), ("reference_gain_wu_waldron_Pa", "--", "WW")):
                ax.axhline((g["peak_tau_control_Pa"] + g[key]) / KPA, color=f"C{j}", ls=ls, lw=1.0,
                           label=f"control peak + Δτ_{name} ({lab})")

    def mc_panel(fig, ax):
        gain_lines(ax)
        fig.set_size_inches(11, 4.5)
        ax.set_position([0.07, 0.12, 0.42, 0.8])
        ax2 = fig.add_axes([0.57, 0.12, 0.4, 0.8])
        ax2.plot(sig / KPA, peaks / KPA, "o", label="peak τ (spgfem)" + (", roots" if controls else ""))
        if controls:
            ax2.plot(sig / KPA, [g["peak_tau_control_Pa"] / KPA for g in reinf], "s", label="peak τ, control")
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
    for g in reinf:
        lab = f"{g['normal_stress_Pa'] / KPA:g}kPa"
        results[f"peak_tau_{lab}_control_Pa"] = g["peak_tau_control_Pa"]
        results[f"gain_{lab}_Pa"] = g["gain_Pa"]
        results[f"gain_wu_waldron_{lab}_Pa"] = g["reference_gain_wu_waldron_Pa"]
        results[f"gain_fibre_bundle_{lab}_Pa"] = g["reference_gain_fibre_bundle_Pa"]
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
    if cfg.roots:
        summary["per_load_control"] = [{k: v for k, v in r.items() if k != "curve"} for r in controls]
        summary["steps_control"] = int(sum(r["steps"] for r in controls))
        summary["root_reinforcement"] = {
            "per_load": reinf,
            "formula": "gain Δτ = peak τ(roots) − peak τ(control, same mesh, root tets as soil); Δτ_WW = 1.2 ΣT_r/A, "
                       "Δτ_FBM = 1.2 max_k k T_(k)/A, T_r = SIGY·A_r (nominal root section), A the specimen area",
            "roots": runs[0]["specimen"]["roots"], "root_breaking_forces_N": runs[0]["specimen"]["root_breaking_forces_N"],
            "root_tets": runs[0]["specimen"]["root_tets"], "mesh": runs[0]["specimen"]["mesh"]}
        if cfg.vtu:
            summary["outputs"] += [f"sigma_{r['normal_stress_Pa'] / KPA:g}kPa_control/fields.pvd" for r in controls]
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
    g = parser.add_argument_group("embedded roots (tetrahedral mesh; each load runs with roots and a control)")
    g.add_argument("--roots", type=int, default=0,
                   help="number of roots crossing the shear plane (default 0: no roots, the hex rig); with roots "
                        f"the default normal load is {', '.join(f'{v / KPA:g}' for v in ROOT_NORMAL_STRESSES)} kPa")
    g.add_argument("--root-diameter-mm", type=float, nargs="+", default=None,
                   help="one diameter per root or one for all, mm (default 1.0 1.5 2.0 2.5, repeated as needed)")
    g.add_argument("--root-inclination-deg", type=float, nargs="+", default=[0.0],
                   help="angle from the vertical in the x–z plane, degrees, one for all or one per root; "
                        "positive: the shear stretches the root (default 0)")
    g.add_argument("--root-circle-mm", type=float, default=None,
                   help="radius of the circle the roots cross the split plane on, mm (default D/4)")
    g.add_argument("--root-card", default=Config.root_card_name, help="root material card (default maize_root_level_8)")
    g.add_argument("--failure-strain", type=float, default=Config.failure_strain,
                   help="root erosion strain MXEPS (default 0.5)")
    g.add_argument("--soil-size-mm", type=float, default=Config.soil_size / MM,
                   help="soil particle spacing of the tetrahedral mesh, mm (default 4)")
    g.add_argument("--inscribed-roots", action="store_true",
                   help="mesh the roots inscribed in their cylinders (section 12–13 %% below πd²/4) instead of "
                        "scaling their radius to the nominal volume (default)")
    g.add_argument("--no-control", action="store_true", help="do not run the control (no gain is reported)")
    g.add_argument("--control", action="store_true", help="run only the control (the rooted mesh, roots given to the soil)")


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
    n = getattr(args, "roots", 0) or 0
    if n:
        if args.normal_kpa is None:
            kw["normal_stresses"] = ROOT_NORMAL_STRESSES
        if args.root_diameter_mm is None:
            d = tuple(DEFAULT_ROOT_DIAMETERS[k % len(DEFAULT_ROOT_DIAMETERS)] for k in range(max(n, 0)))
        else:
            d = tuple(v * MM for v in args.root_diameter_mm)
        kw.update(roots=n, root_diameters=d, root_inclination=tuple(math.radians(v) for v in args.root_inclination_deg),
                  root_card_name=args.root_card, failure_strain=args.failure_strain, soil_size=args.soil_size_mm * MM,
                  run_control=not args.no_control, control=args.control,
                  preserve_root_volume=not args.inscribed_roots)
        if args.root_circle_mm is not None:
            rho = args.root_circle_mm * MM
            kw["root_positions"] = tuple((rho * math.cos(2 * math.pi * k / n), rho * math.sin(2 * math.pi * k / n))
                                         for k in range(n))
    elif n < 0:
        kw["roots"] = n  # refused by validate with the range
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
