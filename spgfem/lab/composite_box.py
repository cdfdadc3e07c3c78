"""Root–soil composite in a box: the wheat root paper's iron-box sample sheared by a cutter through the middle.

Sample (wheat-root-soil-DEM-calibration paper, "Sampling of Wheat Root-Soil Complex": an uncovered
iron box of 250 mm × 250 mm × 200 mm driven into the field around the stubble; shear test on a
universal testing machine, the cutter shearing the midpoint of the roots at 2 mm/s; resistance vs
vertical displacement, depth range 30–100 mm): soil box x, y ∈ [−125, 125] mm, z ∈ [−200, 0] mm
(ground z = 0, stubble centre on the z axis), the iron box as rigid smooth walls (sides held normal
to themselves, bottom fixed, top free).

Roots: a random fibrous system from :func:`geometry.fibrous_roots.generate` (count, length and
diameter distributions, tilt band, seed; reproducible) — straight roots leaving the crown 10 mm
below the surface. They are FEM tetrahedra SHARING the interface nodes with the SPG soil (the mesh
is :func:`geometry.fibrous_roots.mesh_box_with_roots`: ``occ.fragment`` of the box with the roots,
as :mod:`geometry.mesh` fragments the maize stubble with its soil). The references give no continuum
card for wheat roots (the paper calibrates DEM bond parameters); the default root card is the
thinnest maize level, ``maize_root_level_8`` (primary paper Table 4: SIGY = 14.3 MPa), with erosion
MXEPS = 0.5 (as :mod:`spgfem.shear`). The coarse default (4 roots of d = 2.5–3.5 mm, soil spacing
30 mm, blade at 0.15 m/s to 80 mm depth, mass scaling to a 40 µs step) stands in for the many thin
wheat roots so that it runs in minutes on 2 cores (measured: see the summary's wall time).

Soil: the Mohr–Coulomb card of :mod:`spgfem.lab.pullout` (maize inner soil constants, primary paper
Table 3) or ``fhwa`` (``maize_inner_soil``). ``roots = "none"`` is the control: the SAME mesh with
the root tetrahedra given to the soil (every node an SPG particle), so that the difference of the
two runs is the roots' contribution and not a change of resolution.

Cutter: the primary paper's blade (:mod:`geometry.blade`: 100 mm wide, 5 mm thick, 30° single bevel,
arc edge; rigid), its width along x and its thickness along y, in the middle plane y = ``offset``,
moving in −z at ``speed`` from ``clearance`` above the ground to ``stroke`` below it; friction
soil–blade 0.313, roots–blade 0.6 (primary paper Table 2). Loading-rate scaling: the real test runs
at 2 mm/s, the simulation at ``speed`` (default 0.15 m/s; :mod:`spgfem.shear` uses 0.5 m/s; no rate
effects in the cards), with mass scaling (:func:`spgfem.shear._mass_scaling`; selective for the
roots, ``imscl = 1``, the default since 2026-12-18, or conventional with ``imscl = 0``) to
``dt_target``; both are reported with the quasi-static energy check. SPG stabilisation η = 0.01
(``stabilization_eta``; the SPG default is 0.05, see "What depends on the speed" below).

Measured (as :mod:`spgfem.shear`): vertical blade force F (the mean over each output interval,
:meth:`spgfem.contact.RigidTool.mean_reaction`; the shares of soil and roots are sampled) vs blade
displacement and cut depth d, shear stress τ = F/(w·d), the force shares of soil and roots, eroded
root elements, and the blade's contact force on each root it touches (CSV ``root_<i>_force_N``,
summary ``root_contact``: its peak and where; sampled at the outputs). For the roots the blade cuts
(those crossing the plane y = offset within |x| < w/2, above the final depth) the summary gives,
per arm, whether it breaks or slips and what it holds (:func:`anchorage`: C_a = min(T_r, π d L_a c),
T_r = SIGY·A_r the tensile breaking force of the root tension rig; C'_a on the anchored length
outside the blade's band), and the reference lines of the root gain: ΔF_seq (roots met in turn,
:func:`met_in_turn`), ΔF_bundle = max_k k C_(k) over all the arms, and ΔF_sum = Σ C_a. The
shear-plane estimates with every root breaking (Wu–Waldron 1.2 Σ T_r, fibre
bundle 1.2 max_k k T_(k); :func:`reinforcement_estimates`) are kept in the summary, informative:
the default roots cannot break in this soil (every arm is shorter than its anchorage length
L* = SIGY d/(4c) ≈ 140–160 mm).

Speed (measured 2026-12-15, full defaults, root volume preserved, 1 thread): at 1 m/s (the default
until then) the forces are inertia: the control's F_max is 118.6 N at 1 m/s and 58.1 N at 0.3 m/s
(50 mm stroke), the rooted run's 232.4 vs 129.9 N, with KE/IE max 0.423 vs 0.084 (the KE is on the
mass-scaled root nodes — the roots carry 7.95 of the 8.0 kg of added mass, 23 % of the model's mass,
since their 1.3–1.8 mm elements of a 600 MPa, 265 kg/m³ card have steps near 3·10⁻⁷ s — while the
control stays at KE/IE ≤ 0.03). At 0.15 m/s (the default since) the rooted run's KE/IE max is 0.032
(seed 1) and 0.039 (seed 4): quasi-static by the project's criterion; 13 667 steps (80 mm).

Mass scaling of the roots: ``imscl = 1`` (LS-DYNA IMSCL; the default since 2026-12-18) puts the
roots' added mass into their elements' deformation modes only
(:class:`spgfem.mass_scaling.SelectiveMassScaling`): of the 8.0 kg added, 0.15–0.18 kg is then
translational (soil particles and contact nodes) instead of 8.0 kg. Measured (seed 1, 25 mm
stroke, 0.15 m/s, 1 thread): KE/IE max 0.0085 instead of 0.032, wall time 188 vs 186 s (2264
coupled nodes, 43 948 factor nonzeros), and the same root gain: ΔF = 76.0 vs 76.5 N. The roots'
translational inertia is therefore NOT what made the gain depend on the speed (a reading of
2026-12-15 that this measurement refutes); it is what carried the kinetic energy.

What depends on the speed — the SPG stabilisation: with ``kernel_update = "updated"`` it acts on
the displacement since the last reference update (every SMSTEP steps, SPG.md §4), which in a steady
cut grows as v·t and is dropped at each update; its mean force is that of a viscosity
c = W (I − S)ᵀ(I − S) · SMSTEP·Δt/2 on the non-smooth part of the velocity — proportional to the
simulated speed, so loading-rate scaling (75× here) inflates it. Measured (seed 1, IMSCL 1, 25 mm):
F_max of the rooted run 121.8 N at 0.15 m/s with SMSTEP 15 and η = 0.05 (90 µm of blade travel per
update), 107.6 N at 0.075 m/s (45 µm), 120.3 N at 0.075 m/s with SMSTEP 30 (90 µm again); with
η = 0 91.7 / 89.9 N at 0.15 / 0.075 m/s (−1.9 %), with η = 0.01 100.7 / 100.2 N (−0.5 %). At the
SPG default η = 0.05 the case's half-speed check failed (ΔF −12.5 % and −15.2 %, seeds 1 and 4,
2026-12-15), and about 15 N of the 76 N gain was stabilisation force that the real 2 mm/s test
would not have. With η = 0.01 alone (IMSCL 0) seed 4's KE/IE max reached 0.065 — kinetic energy on
the mass-scaled root nodes, which IMSCL 1 takes out of translation. Hence the defaults since
2026-12-18: η = 0.01 and IMSCL 1 (``--eta``, ``--imscl``, ``--smstep`` expose them). Measured
with them (LAB_composite_box, 1 thread per run): KE/IE max 0.0148 / 0.0181 / 0.0151 (seeds 1, 4,
7; was 0.032 / 0.039 for seeds 1, 4), and at half the speed ΔF −1.7 % (70.8 → 69.6 N, seed 1) and
−5.2 % (62.8 → 59.5 N, seed 4).

What the roots add (LAB_composite_box, 0.15 m/s): ΔF = 70.8, 62.8 and 106.6 N (seeds 1, 4, 7; at
18.5, 18.5 and 16.9 mm; 78.5 and 69.5 N for seeds 1 and 4 at η = 0.05, IMSCL 0). The blade's force
on each root shows the roots are met IN TURN and not all at once: seed 4's roots peak at 17.7
(root 0, 53.8 N), 24.2 (root 3, 25.9 N) and 47.2 mm (root 2, 37.9 N); seed 1's at 17.7 (root 0,
43.3 N — a root the blade does not cross: its upper end lies 1.7 mm from the blade's face), 18.5
(root 3, 32.1 N) and 72.6 mm (root 2, 43.0 N). Most roots' forces peak 6–13 mm after the blade
first touches them (seed 1's root 2 keeps loading to 72.6 mm). So the bundle of all the cut arms (ΔF_bundle: 73.4, 100.2, 129.5 N) is no lower estimate for
this rig — all three gains lie below it — and the case compares with ΔF_seq (:func:`met_in_turn`:
33.7, 51.5 and 44.5 N; seed 7's computed and recorded before its runs) and ΔF_sum (100.5, 141.5,
211.2 N): a wide bracket. The roots are pushed and dragged through the soil rather than cut (1, 2
and 10 eroded root elements). A failed run still writes its partial CSV, plot and summary (status
"failed at step N: …"); the seed-1 control at 0.075 m/s with η = 0.05 stopped at 59.7 mm with a
soil particle pushed 1.85 mm into the blade (point contact, SFS = 1; ``contact_sfs = 10``
completes it).
Default wall time (``spgfem lab composite_box``, 2 cores): see docs/lab.md (measured with each
change of the defaults; 13 667 steps, 5 102 particles, 5 634 root tetrahedra for seed 1).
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
from .pullout import soil_card
from .root_tension import root_card

NAME = "composite_box"
TITLE = "Root–soil composite in the 250 × 250 × 200 mm iron box, sheared by a blade through the middle"
MM = 1e-3
REAL_SPEED = 2.0 * MM                     # wheat-root-soil-DEM-calibration paper: 2 mm/s
FRICTION = {"soil": 0.313, "roots": 0.6}  # primary paper Table 2 (soil–blade, stubble–blade)
WW_FACTOR = 1.2                           # Wu–Waldron root-orientation factor k' (issue #9)
BOX = (250.0 * MM, 250.0 * MM, 200.0 * MM)


@dataclass
class Config:
    """Composite box shear (SI units; angles in rad).

    roots : "fibrous" (random system) or "none" (control: same mesh, roots given to the soil).
    root_count, root_length_mean, root_length_sd, root_diameter_median, root_diameter_sigma,
    root_diameter_min, root_diameter_max, root_tilt_min, root_tilt_max, crown_radius, seed :
        the generator's parameters (:class:`geometry.fibrous_roots.FibrousRootParams`).
    root_card_name, root_card : the root card and overrides; failure_strain : its erosion MXEPS.
    soil_model, card : soil model ("mohr_coulomb" | "fhwa") and soil-card overrides.
    preserve_root_volume : mesh each root with its nominal volume (its radius scaled until the
        tetrahedra's volume is within 1 % of the cylinder's; the inscribed mesh is 12–13 % below,
        and the root's strength SIGY·A with it); default True.
    soil_size : particle spacing away from the roots, m; root_size_factor : element size on a root
        / its radius; growth : size increase per metre away from a root.
    speed : simulated blade speed, m/s; stroke : final cut depth, m (≤ 0.15); clearance : start gap, m.
    offset : the cutting plane y (m); friction_soil, friction_roots : blade friction coefficients.
    contact_sfs : LS-DYNA SFS of the blade contact (penalty k = 0.1·SFS·K·V^{1/3}, both groups);
        default 1. A particle pushed through the blade (the run stops with "a node penetrated …")
        needs a larger SFS; the contact nodes' mass scaling follows the stiffer penalty. Measured
        (seed-1 control at 0.075 m/s, which stops at 59.7 mm with SFS = 1): SFS = 10 completes the
        80 mm; over the common 59.5 mm the force changes by +2.5 % (max 53.5 vs 52.2 N) and +2.6 %
        (mean 36.3 vs 35.3 N), and the added mass stays 0.205 kg.
    imscl : mass scaling of the roots, LS-DYNA IMSCL: 1 (default) selective — the added mass in the
        elements' deformation modes only, 0 conventional (lumped).
    smstep : steps between SPG reference updates (LS-DYNA SMSTEP), default 15.
    stabilization_eta : η of the soil's SPG displacement-smoothing penalty, default 0.01 in this rig
        (the SPG default 0.05 acts as a viscosity here; see the module docstring).
    bond_fs : SPG bond failure FS; dt_target : step after mass scaling, s (None: the median soil
        particle step × TSSFAC — about 2.3e-5 s with roots, 2× slower); tau_min_depth : the peak τ
        is taken over d ≥ this depth, m.
    """

    roots: str = "fibrous"
    root_count: int = 4
    root_length_mean: float = 100.0 * MM
    root_length_sd: float = 25.0 * MM
    root_diameter_median: float = 3.0 * MM
    root_diameter_sigma: float = 0.2
    root_diameter_min: float = 2.5 * MM
    root_diameter_max: float = 3.5 * MM
    root_tilt_min: float = math.radians(15.0)
    root_tilt_max: float = math.radians(60.0)
    crown_radius: float = 15.0 * MM
    seed: int = 1
    root_card_name: str = "maize_root_level_8"
    root_card: dict = field(default_factory=dict)
    failure_strain: float = 0.5
    soil_model: str = "mohr_coulomb"
    card: dict = field(default_factory=dict)
    soil_size: float = 30.0 * MM
    root_size_factor: float = 1.0
    preserve_root_volume: bool = True
    growth: float = 0.8
    speed: float = 0.15
    stroke: float = 80.0 * MM
    clearance: float = 2.0 * MM
    offset: float = 0.0
    friction_soil: float = FRICTION["soil"]
    friction_roots: float = FRICTION["roots"]
    contact_sfs: float = 1.0
    imscl: int = 1
    smstep: int = 15
    stabilization_eta: float = 0.01
    bond_fs: float = 0.3
    dt_target: float | None = 4e-5
    tssfac: float = 0.9
    damping: float = 0.0
    tau_min_depth: float = 10.0 * MM
    samples: int = 100
    vtu_every: int = 5
    vtu: bool = True

    def root_params(self):
        from geometry.fibrous_roots import FibrousRootParams

        return FibrousRootParams(count=int(self.root_count), length_mean=self.root_length_mean,
                                 length_sd=self.root_length_sd, length_min=0.4 * self.root_length_mean,
                                 length_max=1.6 * self.root_length_mean, diameter_median=self.root_diameter_median,
                                 diameter_sigma=self.root_diameter_sigma, diameter_min=self.root_diameter_min,
                                 diameter_max=self.root_diameter_max, tilt_min=self.root_tilt_min,
                                 tilt_max=self.root_tilt_max, crown_radius=self.crown_radius, seed=int(self.seed),
                                 box_lower=(-BOX[0] / 2, -BOX[1] / 2, -BOX[2]), box_upper=(BOX[0] / 2, BOX[1] / 2, 0.0))

    def validate(self) -> "Config":
        from geometry.fibrous_roots import RootGenerationError

        if self.roots not in ("fibrous", "none"):
            raise UserError(f"{NAME}: roots = {self.roots!r} is not one of fibrous, none")
        check(NAME, "root_count", self.root_count, 1, 200, lo_open=False)
        for name in ("root_length_mean", "root_diameter_median", "root_diameter_min", "root_diameter_max"):
            check(NAME, name, getattr(self, name), 0.0, 0.5, unit="m")
        if self.root_length_mean * 1.6 + 20 * MM > BOX[2] * 1.5:
            raise UserError(f"{NAME}: the roots are longer than the box: root_length_mean = "
                            f"{self.root_length_mean * 1e3:g} mm (up to 1.6× drawn) cannot fit the "
                            f"{BOX[0] * 1e3:g} × {BOX[1] * 1e3:g} × {BOX[2] * 1e3:g} mm box")
        check(NAME, "soil_size", self.soil_size, 0.0, 50 * MM, unit="m")
        check(NAME, "root_size_factor", self.root_size_factor, 0.0, 1.0)
        check(NAME, "growth", self.growth, 0.0, 10.0)
        check(NAME, "speed", self.speed, 0.0, 5.0, unit="m/s")
        check(NAME, "stroke", self.stroke, 0.0, 0.15, unit="m")
        check(NAME, "clearance", self.clearance, 0.0, 0.05, unit="m")
        if not (abs(self.offset) + 2.5 * MM < BOX[1] / 2):
            raise UserError(f"{NAME}: offset = {self.offset * 1e3:g} mm puts the blade outside the box")
        check(NAME, "friction_soil", self.friction_soil, 0.0, 2.0, lo_open=False)
        check(NAME, "friction_roots", self.friction_roots, 0.0, 2.0, lo_open=False)
        check(NAME, "contact_sfs", self.contact_sfs, 0.0, 1e4)
        if (isinstance(self.smstep, bool) or not isinstance(self.smstep, (int, float))
                or not float(self.smstep).is_integer() or not 1 <= self.smstep <= 10000):
            raise UserError(f"{NAME}: smstep = {self.smstep!r} (steps between SPG reference updates, LS-DYNA SMSTEP) "
                            "must be an integer in [1, 10000]")
        check(NAME, "stabilization_eta", self.stabilization_eta, 0.0, 10.0, lo_open=False)
        if self.imscl not in (0, 1):
            raise UserError(f"{NAME}: imscl = {self.imscl!r} is outside the allowed values 0 (conventional mass "
                            "scaling of the roots) and 1 (selective mass scaling)")
        check(NAME, "failure_strain", self.failure_strain, 0.0, 10.0)
        check(NAME, "bond_fs", self.bond_fs, 0.0, None)
        check(NAME, "tssfac", self.tssfac, 0.0, 1.0)
        check(NAME, "damping", self.damping, 0.0, None, lo_open=False)
        check(NAME, "samples", self.samples, 9, 100000, lo_open=False)
        check(NAME, "vtu_every", self.vtu_every, 1, None, lo_open=False)
        if self.dt_target is not None:
            check(NAME, "dt_target", self.dt_target, 0.0, 1e-2, unit="s")
        try:
            self.root_params().validate()
        except RootGenerationError as exc:
            raise UserError(f"{NAME}: {exc}") from None
        soil_card(self.soil_model, self.card)
        root_card(self.root_card_name, self.root_card, self.failure_strain)
        return self


# ---------------------------------------------------------------------------------------------
def crossing_fraction(root, offset: float) -> float | None:
    """Fraction f ∈ (0, 1) of the root's length from its start to where it crosses the plane
    y = offset (None if it does not cross)."""
    a, b = float(root.start[1]) - offset, float(root.end[1]) - offset
    return None if a * b >= 0 else a / (a - b)


def crossing_point(root, offset: float) -> np.ndarray | None:
    """Where the root crosses the plane y = offset (m), None if it does not."""
    f = crossing_fraction(root, offset)
    if f is None:
        return None
    s = np.asarray(root.start, float)
    return s + (np.asarray(root.end, float) - s) * f


def cut_roots(roots, offset: float, width: float, depth: float) -> list[int]:
    """Indices of the roots the blade cuts: crossing the plane y = offset at |x| < w/2, z > −depth."""
    out = []
    for i, r in enumerate(roots):
        p = crossing_point(r, offset)
        if p is not None and abs(p[0]) < width / 2 and p[2] > -depth:
            out.append(i)
    return out


def reinforcement_estimates(strengths) -> dict:
    """Shear-plane estimates with every root breaking (informative for the blade, see
    :func:`anchorage`): ΔF_WW = 1.2 Σ T_r and the fibre-bundle ΔF_FBM = 1.2 max_k k T_(k) (N)."""
    T = np.asarray(strengths, float)
    fbm = WW_FACTOR * bundle_strength(T)
    return {"wu_waldron_N": float(WW_FACTOR * T.sum()), "fibre_bundle_N": fbm, "n_cut_roots": int(T.size),
            "sum_breaking_force_N": float(T.sum())}


def soil_cohesion(card: dict) -> float:
    """The soil card's cohesion c (Pa): CVAL (``mohr_coulomb``) or COH (``fhwa``)."""
    if card["model"] == "mohr_coulomb":
        return float(card["CVAL"])
    if card["model"] == "fhwa":
        return float(card["COH"])
    raise UserError(f"{NAME}: no cohesion field known for soil model {card['model']!r}")


def anchorage(roots, cut, offset: float, sigy: float, cohesion: float, young_modulus: float | None = None,
              band_half_width: float | None = None) -> dict:
    """Break or slip: what each arm of a cut root can hold, and the blade-cut estimates built on it.

    The blade meets root r at its crossing with the plane y = offset and splits it into two arms
    (lengths L_a to the root's ends, neither anchored by anything but soil: the generator's roots
    are not joined at the crown). Pulled towards the blade, an arm holds at most the lesser of

        T_r = SIGY·π d²/4   (the root breaks; LAB_root_tension)   and
        P_a = π d L_a c     (the arm slips out: the rigid-plastic bond value of the pull-out rig,
                             LAB_pullout, with the soil's cohesion c; the rig has no gravity, so no
                             normal stress adds friction to the interface),

    so an arm breaks only if it is longer than the anchorage length L* = T_r/(π d c) = SIGY d/(4c)
    (Waldron & Dakessian 1981; Pollen 2007: a root contributes the lesser of its breaking and its
    pull-out force). The blade edge separates the arms (root–blade friction 0.6 makes the capstan
    ratio e^{0.6·π/2} ≈ 2.6 over a quarter wrap), so each arm a of each cut root is one fibre of
    capacity C_a = min(T_r, P_a), and the root gain of the vertical blade force lies between

        ΔF_bundle = max_k k·C_(k)   (C_(1) ≥ C_(2) ≥ …: the arms mobilise one after the other and
                                     drop out in turn, equal load sharing — the fibre-bundle form)
        ΔF_sum    = Σ_a C_a         (all arms mobilised together and pulled vertical).

    ``band_half_width`` (t/2, half the blade thickness) gives each arm its ANCHORED length
    L'_a = max(0, L_a − (t/2 + r cos β)/sin β): the root's surface is inside the blade's band
    |y − offset| ≤ t/2 while its axis is within t/2 + r cos β of the plane (β the angle between
    the root and the blade plane), and that part is pushed or cut by the blade itself; the anchored
    capacity is C'_a = min(T_r, π d L'_a c) (L'_a = L_a without a band). ``young_modulus`` (the
    root card's E) adds the depth-aware lower estimate ΔF_seq of :func:`met_in_turn`, built on C'_a.
    The verification case compares the gain with ΔF_seq ≤ ΔF ≤ ΔF_sum.

    Neither the 1.2 of Wu–Waldron (sin θ + cos θ tan φ of a root crossing a shear ZONE, whose
    tension also raises the normal stress there) nor the soil's friction enters: the blade's
    vertical force from a root is the vertical resultant of its arm tensions, ≤ their sum. Left out
    (both raise the gain above ΔF_sum): the soil's bearing on the arms pushed sideways, and a stiffer
    root than the soil it replaces. For the default roots (d ≈ 3 mm, SIGY = 14.3 MPa, c = 68.5 kPa)
    L* ≈ 157 mm: longer than any arm in the 250 mm box, so every root SLIPS and the shear-plane
    estimates of :func:`reinforcement_estimates`, which assume breaking, do not apply.
    """
    arms = []
    for i in cut:
        r = roots[i]
        f = crossing_fraction(r, offset)
        length = float(r.length)
        T = float(sigy) * r.area
        L_star = T / (math.pi * r.diameter * cohesion)
        crossing_depth = float(-crossing_point(r, offset)[2])
        axis = np.asarray(r.end, float) - np.asarray(r.start, float)
        tilt = math.degrees(math.acos(min(1.0, abs(float(axis[2])) / float(np.linalg.norm(axis)))))
        sin_beta = abs(float(axis[1])) / float(np.linalg.norm(axis))   # angle β between the root and the blade plane
        # the root's surface reaches |y − offset| = t/2 while its axis is within t/2 + r cos β of the plane
        cos_beta = math.sqrt(max(0.0, 1.0 - sin_beta ** 2))
        in_band = ((band_half_width + r.radius * cos_beta) / max(sin_beta, 1e-12)
                   if band_half_width is not None else 0.0)
        for side, La in (("start", f * length), ("end", (1.0 - f) * length)):
            P = math.pi * r.diameter * La * cohesion
            L_anch = max(0.0, La - in_band)
            P_anch = math.pi * r.diameter * L_anch * cohesion
            arms.append({"root": int(i), "side": side, "length_m": float(La), "diameter_m": float(r.diameter),
                         "crossing_depth_m": crossing_depth, "tilt_from_vertical_deg": tilt,
                         "angle_to_blade_plane_deg": math.degrees(math.asin(min(1.0, sin_beta))),
                         "breaking_force_N": T, "pullout_force_N": float(P), "capacity_N": float(min(T, P)),
                         "anchored_length_m": float(L_anch), "anchored_capacity_N": float(min(T, P_anch)),
                         "anchorage_length_m": float(L_star), "regime": "break" if P >= T else "slip"})
    C = np.array([a["capacity_N"] for a in arms], float)
    out = {"arms": arms, "blade_sum_N": float(C.sum()), "blade_bundle_N": bundle_strength(C),
           "cohesion_Pa": float(cohesion), "n_slipping_arms": int(sum(a["regime"] == "slip" for a in arms)),
           "n_arms": len(arms),
           "formula": "C_a = min(SIGY·A_r, π d L_a c); ΔF_bundle = max_k k C_(k); ΔF_sum = Σ C_a"}
    if young_modulus is not None:
        out.update(met_in_turn(arms, young_modulus))
    return out


def young_modulus(card: dict) -> float:
    """E = 9KG/(3K + G) of a card (Pa), from its model's bulk and shear moduli."""
    import materials

    model = materials.get(card["model"])
    K, G = model.bulk_modulus(card), model.shear_modulus(card)
    return 9.0 * K * G / (3.0 * K + G)


def anchorage_of_run(summary: dict) -> dict:
    """:func:`anchorage` recomputed from a run's summary (its roots, cut list, cards and blade), so
    that a stored run is compared with the current estimate."""
    from geometry.blade import BladeParams
    from geometry.fibrous_roots import StraightRoot

    cfg = summary["config"]
    roots = [StraightRoot(tuple(r["start"]), tuple(r["direction"]), r["length"], r["diameter"])
             for r in summary["roots"]["roots"]]
    thickness = summary.get("build", {}).get("blade", {}).get("thickness", BladeParams().thickness)
    return rig_anchorage(roots, summary["roots"]["cut_by_blade"], cfg["offset"], summary["root_card"],
                         summary["soil_card"], thickness)


def rig_anchorage(roots, cut, offset: float, root_card: dict, soil_card: dict, blade_thickness: float) -> dict:
    """:func:`anchorage` as the rig uses it: SIGY and E of the root card, the soil's cohesion, the
    blade's band t/2 (one place for :func:`build` and :func:`anchorage_of_run`)."""
    return anchorage(roots, cut, offset, float(root_card["SIGY"]), soil_cohesion(soil_card),
                     young_modulus=young_modulus(root_card), band_half_width=blade_thickness / 2)


def bundle_strength(capacities) -> float:
    """Fibre-bundle strength max_k k·C_(k) of fibres with capacities C (N), C_(1) ≥ C_(2) ≥ … (equal
    load sharing; the weakest drop out in turn). 0 for no fibre."""
    C = np.sort(np.asarray(capacities, float))[::-1]
    return float(max((k + 1) * C[k] for k in range(C.size))) if C.size else 0.0


def mobilisation_travel(arm: dict, young_modulus: float) -> float:
    """Blade travel (m) after it meets the root until arm a holds its anchored capacity C'_a,
    estimated from the elastic stretch of its anchored length L'_a under a uniform interface
    shear: δ_a = C'_a L'_a / (2 E A_r), taken
    along the arm and seen by a vertical blade as δ_a / cos θ_a (θ_a: the arm's tilt from the
    vertical, cos θ floored at 0.1). The soil's shear strain at the interface adds
    c r₀ ln(r_m/r₀)/G (Randolph & Wroth 1978), ≈ 0.3 mm for the default card, left out."""
    area = math.pi * arm["diameter_m"] ** 2 / 4.0
    stretch = arm["anchored_capacity_N"] * arm["anchored_length_m"] / (2.0 * young_modulus * area)
    return float(stretch / max(math.cos(math.radians(arm["tilt_from_vertical_deg"])), 0.1))


def met_in_turn(arms: list[dict], young_modulus: float) -> dict:
    """Depth-aware lower estimate of the root gain: the blade meets the cut roots IN TURN.

    The blade meets root r at its crossing depth z_r; its arms reach their capacities within the
    mobilisation travel δ_a (:func:`mobilisation_travel`, ≤ 2 mm for the default roots) and,
    past their peak, the soil bonds along them are broken (bond failure): an arm that slipped holds
    little. Roots whose crossing depths lie within the largest δ of each other are loaded together
    (one group); groups further apart are loaded one after the other. The gain is then at least the
    largest group's fibre-bundle strength

        ΔF_seq = max_groups max_k k·C'_(k)   (the arms of the group's roots, equal load sharing)

    A group is the set of roots met within δ = max_a δ_a after one of them (a sliding window, not a
    chain: roots at 0, 0.9δ and 1.8δ make two groups). Each arm gets its travel written into its
    dict (``mobilisation_travel_m``).

    — against ΔF_bundle = max_k k C_(k) over ALL the cut arms, which lets every root hold together
    whatever its depth, and is a lower estimate only when the roots cross the blade plane at about
    one depth. Each C'_a here is the ANCHORED capacity min(T_r, π d L'_a c) of :func:`anchorage`:
    the part of the arm outside the blade's band — inside it the root is pushed or cut by the blade
    itself and anchors nothing. The c-only strength is the least a
    pressed arm's Mohr–Coulomb interface holds (friction only adds). Not a bound where bending or
    progressive interface failure stops an arm short of its capacity. Measured (2026-12-18, seeds
    1 and 4, the blade force on each root): most roots' contact forces peak 6–13 mm after the blade
    first touches them, not within δ (0.5–1.2 mm for seeds 1, 4, 7) — so the window groups fewer
    roots than the rig does, which keeps ΔF_seq on the low side."""
    if not arms:
        return {"blade_sequence_N": 0.0, "groups": [], "mobilisation_travel_max_m": 0.0}
    travel = [mobilisation_travel(a, young_modulus) for a in arms]
    window = max(travel)
    by_root = {}
    for a, t in zip(arms, travel):
        a["mobilisation_travel_m"] = t
        by_root.setdefault(a["root"], []).append(a)
    depth = {r: by_root[r][0]["crossing_depth_m"] for r in by_root}
    order = sorted(by_root, key=lambda r: depth[r])
    rows = []
    for j, first in enumerate(order):        # the roots met within δ after root `first`
        g = [r for r in order[j:] if depth[r] - depth[first] <= window]
        if rows and set(g) <= set(rows[-1]["roots"]):
            continue
        caps = [a["anchored_capacity_N"] for r in g for a in by_root[r]]
        rows.append({"roots": [int(r) for r in g], "depths_m": [depth[r] for r in g],
                     "bundle_N": bundle_strength(caps), "sum_N": float(sum(caps))})
    return {"blade_sequence_N": max(x["bundle_N"] for x in rows), "groups": rows, "mobilisation_travel_max_m": window}


def build(cfg: Config):
    """Roots, mesh, model, providers (soil, roots, blade), constraints, mass scaling."""
    import materials

    from geometry.blade import BladeParams, blade_surface
    from geometry.fibrous_roots import generate, mesh_box_with_roots

    from spgfem.contact import ContactGroup, RigidTool, sdf_from_triangles, surface_nodes
    from spgfem.fem import FEMOptions, FEMPart
    from spgfem.model import Model, renumber
    from spgfem.providers import FixedComponents
    from spgfem.shear import BLADE_SDF_BAND, BLADE_SDF_SPACING, BLADE_SURFACE_SIZE, _mass_scaling
    from spgfem.spg import SPGOptions, SPGPart

    cfg.validate()
    t0 = time.perf_counter()
    roots = generate(cfg.root_params())
    lo = np.array([-BOX[0] / 2, -BOX[1] / 2, -BOX[2]])
    hi = np.array([BOX[0] / 2, BOX[1] / 2, 0.0])
    mesh = mesh_box_with_roots(lo, hi, roots, soil_size=cfg.soil_size, root_size_factor=cfg.root_size_factor,
                               growth=cfg.growth, preserve_volume=cfg.preserve_root_volume)
    t_mesh = time.perf_counter() - t0
    scard = soil_card(cfg.soil_model, cfg.card)
    rcard = root_card(cfg.root_card_name, cfg.root_card, cfg.failure_strain)
    with_roots = cfg.roots == "fibrous"
    if with_roots:
        parts = {"soil": dict(kind="spg", cell_type="tetra", cells=mesh.soil, material=scard),
                 "roots": dict(kind="fem", cell_type="tetra", cells=mesh.roots, material=rcard)}
    else:  # control: the same mesh, the root tetrahedra are soil
        parts = {"soil": dict(kind="spg", cell_type="tetra", cells=np.vstack([mesh.soil, mesh.roots]),
                              material=scard)}
    bp = BladeParams(mesh_size=BLADE_SURFACE_SIZE, height=cfg.stroke + 60.0 * MM)
    cut = cut_roots(roots, cfg.offset, bp.width, cfg.stroke)
    keep_sets = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max") + tuple(f"root_{i}" for i in range(len(roots)))
    nodes, cellsets, sets, _, _ = renumber(mesh.nodes, {k: (v["cell_type"], v["cells"]) for k, v in parts.items()},
                                           node_sets={k: v for k, v in mesh.node_sets.items() if k in keep_sets})
    for k, (_, conn) in cellsets.items():
        parts[k]["cells"] = conn
    model = Model.from_arrays(nodes, parts)
    X = model.X
    ps = model.parts["soil"]
    soil = SPGPart(X, ps.node_ids, ps.cells, ps.cell_type, ps.material, name="soil",
                   options=SPGOptions(kernel_update="updated", update_interval=int(cfg.smstep), bond_failure=1,
                                      fs=cfg.bond_fs, stabilization_eta=cfg.stabilization_eta))
    providers = [soil]
    rootp = None
    if with_roots:
        pr = model.parts["roots"]
        rootp = FEMPart(X, pr.cells, pr.cell_type, pr.material, name="roots", options=FEMOptions(on_inversion="erode"))
        providers.append(rootp)
    # blade (as spgfem.shear): edge centre `clearance` above the ground, in the plane y = offset
    surf = blade_surface(bp)
    edge_z0 = cfg.clearance
    grid = sdf_from_triangles(surf.vertices + np.array([0.0, cfg.offset, edge_z0]), surf.triangles,
                              spacing=BLADE_SDF_SPACING, band=BLADE_SDF_BAND)
    reach = (np.abs(X[:, 0]) <= bp.width / 2 + 10 * MM) & (np.abs(X[:, 1] - cfg.offset) <= bp.thickness / 2 + 10 * MM)
    K_soil = materials.get(scard["model"]).bulk_modulus(scard)
    groups = []
    taken = np.zeros(model.n_nodes, bool)
    if with_roots:
        s_ids = surface_nodes(model.parts["roots"].cells, "tetra")
        s_ids = s_ids[reach[s_ids]]
        if s_ids.size:
            vol = model.nodal_volume("roots")
            groups.append(ContactGroup("roots", s_ids, materials.get(rcard["model"]).bulk_modulus(rcard), vol[s_ids],
                                       fs=cfg.friction_roots, sfs=cfg.contact_sfs))
            taken[s_ids] = True
    ids = ps.node_ids[reach[ps.node_ids] & ~taken[ps.node_ids]]
    vol = model.nodal_volume("soil")
    groups.append(ContactGroup("soil", ids, K_soil, vol[ids], fs=cfg.friction_soil, sfs=cfg.contact_sfs))
    blade = RigidTool(grid, groups, velocity=(0.0, 0.0, -cfg.speed), name="blade")
    providers.append(blade)
    cons = [FixedComponents(sets["z_min"], (0, 1, 2), name="box_bottom"),
            FixedComponents(np.union1d(sets["x_min"], sets["x_max"]), (0,), name="box_walls_x"),
            FixedComponents(np.union1d(sets["y_min"], sets["y_max"]), (1,), name="box_walls_y")]
    ms = _mass_scaling(SimpleNamespace(dt_target=cfg.dt_target, tssfac=cfg.tssfac), model, providers,
                       {"inner_soil": soil}, reach, imscl=int(cfg.imscl) if with_roots else 0)
    # per root within the blade's reach: which of the blade's contact nodes are its own (the blade
    # force on each root; roots that do not cross the blade plane can still touch its faces)
    per_root = {}
    if with_roots:
        for i in range(len(roots)):
            mask = np.isin(blade.ids, sets.get(f"root_{i}", np.zeros(0, np.int64)))
            if mask.any():
                per_root[i] = mask
        if per_root and np.vstack(list(per_root.values())).sum(axis=0).max() > 1:
            raise UserError(f"{NAME}: two roots share a contact node (the generator keeps roots apart; "
                            "the per-root blade force needs disjoint roots)")
    T_r = [float(rcard["SIGY"]) * roots[i].area for i in cut]
    anchor = rig_anchorage(roots, cut, cfg.offset, rcard, scard, bp.thickness)
    info = {"mesh": mesh.quality, "mesh_seconds": t_mesh, "build_seconds": time.perf_counter() - t0,
            "blade": dataclasses.asdict(bp), "blade_start_edge_z": edge_z0,
            "contact_groups": {g.name: int(np.size(g.node_ids)) for g in groups}}
    return SimpleNamespace(model=model, providers=providers, constraints=cons, soil=soil, roots_part=rootp,
                           blade=blade, bp=bp, edge_z0=edge_z0, mass_scaling=ms, roots=roots, cut=cut,
                           per_root_contact=per_root,
                           estimates=reinforcement_estimates(T_r), anchorage=anchor, info=info, soil_card=scard,
                           root_card=rcard,
                           mesh=mesh)


def run(cfg: Config, out_dir, progress: bool = True) -> dict:
    """Run the composite box shear; writes composite_box.csv/.png, summary.json, history.csv, VTU/PVD."""
    from spgfem.integrator import Simulation, new_state
    from spgfem.output import RunOutput
    from spgfem.shear import ShearRecord, cut_depth

    from .common import run_simulation

    cfg = cfg.validate()
    t_wall = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    b = build(cfg)
    state = new_state(b.model.X)
    sim = Simulation(state, b.providers, b.constraints, damping=cfg.damping, **b.mass_scaling.simulation_kwargs())
    end_time = (b.edge_z0 + cfg.stroke) / cfg.speed
    rec = ShearRecord()
    share = {"soil_N": [], "roots_N": [], "eroded": [], "per_root_N": {i: [] for i in b.per_root_contact}}
    w = b.bp.width

    def measure(s):
        t = s.state.t
        depth = cut_depth(b.edge_z0, cfg.speed * t)
        # the blade force averaged over the output interval (a load cell; as spgfem.shear)
        rec.add(t, cfg.speed * t, float(b.blade.mean_reaction(reset=True)[2]), depth, w)
        g = b.blade.group_reaction()
        share["soil_N"].append(float(g["soil"][2]) if "soil" in g else 0.0)
        share["roots_N"].append(float(g["roots"][2]) if "roots" in g else 0.0)
        share["eroded"].append(b.roots_part.n_eroded if b.roots_part is not None else 0)
        for i, mask in b.per_root_contact.items():
            share["per_root_N"][i].append(-float(b.blade.fc[mask, 2].sum()))

    out = RunOutput(out_dir, b.model, b.providers, inputs={"config": dataclasses.asdict(cfg)}, vtu=cfg.vtu)
    try:
        status = run_simulation(sim, end_time, out=out, measure=measure, interval=end_time / cfg.samples,
                                progress=progress, desc=NAME, vtu_every=cfg.vtu_every,
                                postfix=lambda s: f"F {b.blade.reaction[2]:7.1f} N",
                                on_interrupt=lambda s, status: _finish(cfg, b, rec, share, sim, out_dir, status, t_wall))
    finally:
        out.history.close()
    return _finish(cfg, b, rec, share, sim, out_dir, status, t_wall)


def _finish(cfg, b, rec, share, sim, out_dir, status, t_wall):
    from geometry.fibrous_roots import describe

    from spgfem.quasistatic import loading_rate_scaling
    from spgfem.shear import analyse

    from .common import counts, peak_rss_bytes

    a = rec.arrays()
    res = analyse(rec, cfg.tau_min_depth)
    res.update({f"root_{k}": v for k, v in b.estimates.items()})
    res["root_blade_bundle_N"] = b.anchorage["blade_bundle_N"]
    res["root_blade_sum_N"] = b.anchorage["blade_sum_N"]
    res["root_blade_sequence_N"] = b.anchorage["blade_sequence_N"]
    res["root_slipping_arms"] = b.anchorage["n_slipping_arms"]
    res["root_arms"] = b.anchorage["n_arms"]
    res["eroded_root_elements"] = int(b.roots_part.n_eroded) if b.roots_part is not None else 0
    res["max_root_force_share_N"] = float(np.max(share["roots_N"])) if share["roots_N"] else 0.0
    res["root_contact"] = {}
    for i, f in share["per_root_N"].items():
        f = np.asarray(f, float)
        k = int(np.argmax(f)) if f.size else 0
        res["root_contact"][str(i)] = {"cut": int(i) in b.cut, "max_force_N": float(f[k]) if f.size else 0.0,
                                       "cut_depth_at_max_m": float(a["depth"][k]) if f.size else 0.0}
    cols = {"time_s": a["time"], "blade_displacement_m": a["displacement"], "vertical_force_N": a["force"],
            "cut_depth_m": a["depth"], "shear_stress_Pa": a["shear_stress"],
            "soil_force_N": np.asarray(share["soil_N"]), "root_force_N": np.asarray(share["roots_N"]),
            "eroded_root_elements": np.asarray(share["eroded"], float)}
    cols.update({f"root_{i}_force_N": np.asarray(f, float) for i, f in share["per_root_N"].items()})
    roots_desc = describe(b.roots)
    roots_desc["cut_by_blade"] = list(map(int, b.cut))
    summary = {
        "status": status, "results": res, "config": dataclasses.asdict(cfg), "soil_card": b.soil_card,
        "root_card": b.root_card, "roots": roots_desc, "counts": counts(b.model), "steps": int(sim.state.step),
        "time": float(sim.state.t), "dt": float(sim.dt), "mass_scaling": b.mass_scaling.summary(), "build": b.info,
        "quasi_static": {"energy_ratio": quasi_static_check(Path(out_dir) / "history.csv"),
                         "loading_rate": loading_rate_scaling(REAL_SPEED, cfg.speed)},
        "reference": {"blade_bundle_N": b.anchorage["blade_bundle_N"], "blade_sum_N": b.anchorage["blade_sum_N"],
                      "blade_formula": b.anchorage["formula"], "anchorage": b.anchorage,
                      "wu_waldron_N": b.estimates["wu_waldron_N"], "fibre_bundle_N": b.estimates["fibre_bundle_N"],
                      "formula": "(break assumed, informative) ΔF_WW = 1.2 Σ T_r, ΔF_FBM = 1.2 max_k k T_(k), "
                                 "T_r = SIGY·A_r of the cut roots",
                      "measured_ultimate_force_N": 445.0,
                      "measured_source": "wheat-root-soil-DEM-calibration paper: mean ultimate shear force of "
                                         "8 WRSC samples (real wheat roots; not this coarse stand-in)"},
        "peak_rss_bytes": peak_rss_bytes(),
        "outputs": ["history.csv"] + (["fields.pvd"] if cfg.vtu else []),
    }
    refs = []
    if b.estimates["n_cut_roots"]:
        refs = [(b.anchorage["blade_sum_N"], "root gain ΔF_sum = Σ min(T_r, πdL_a c)"),
                (b.anchorage["blade_bundle_N"], "root gain ΔF_bundle (all arms, in turn)"),
                (res["root_blade_sequence_N"], "root gain ΔF_seq (roots met in turn)")]
    return write_outputs(out_dir, NAME, cols, summary, x="blade_displacement_m",
                         y=["vertical_force_N", "soil_force_N", "root_force_N"], xlabel="blade displacement (mm)",
                         ylabel="vertical blade force (N)", scale=(1e3, 1.0),
                         labels={"vertical_force_N": "blade force", "soil_force_N": "on soil",
                                 "root_force_N": "on roots"},
                         title=f"composite box, roots = {cfg.roots} ({len(b.roots)} generated, {len(b.cut)} cut)",
                         reference_lines=refs, wall_time=time.perf_counter() - t_wall)


# ---------------------------------------------------------------------------------------------
def add_arguments(parser) -> None:
    g = parser.add_argument_group("composite box")
    g.add_argument("--roots", default=Config.roots, choices=("fibrous", "none"),
                   help="random fibrous roots, or none (control: same mesh, all soil)")
    g.add_argument("--count", type=int, default=Config.root_count, help="number of roots")
    g.add_argument("--diameter-mm", type=float, default=Config.root_diameter_median / MM, help="median root diameter, mm")
    g.add_argument("--length-mm", type=float, default=Config.root_length_mean / MM, help="mean root length, mm")
    g.add_argument("--seed", type=int, default=Config.seed, help="seed of the root generator")
    g.add_argument("--soil", dest="soil_model", default=Config.soil_model, choices=("mohr_coulomb", "fhwa"))
    g.add_argument("--soil-size-mm", type=float, default=Config.soil_size / MM, help="soil particle spacing, mm")
    g.add_argument("--speed", type=float, default=Config.speed, help="simulated blade speed, m/s (real: 0.002)")
    g.add_argument("--stroke-mm", type=float, default=Config.stroke / MM, help="final cut depth, mm")
    g.add_argument("--sfs", type=float, default=Config.contact_sfs,
                   help="penalty scale SFS of the blade contact (raise it when a particle is pushed through the blade)")
    g.add_argument("--smstep", type=int, default=Config.smstep,
                   help="steps between SPG reference updates (LS-DYNA SMSTEP; the stabilisation acts on the "
                        "displacement since the last one)")
    g.add_argument("--eta", type=float, default=Config.stabilization_eta,
                   help="η of the SPG displacement-smoothing stabilisation (its force grows with the blade travel "
                        "per reference update: see the module docstring)")
    g.add_argument("--imscl", type=int, default=Config.imscl, choices=(0, 1),
                   help="mass scaling of the root elements: 1 selective (translational mass physical), 0 conventional")


def config_from_args(args) -> Config:
    d = args.diameter_mm * MM
    return Config(roots=args.roots, root_count=args.count, root_diameter_median=d,
                  root_diameter_min=min(Config.root_diameter_min, d), root_diameter_max=max(Config.root_diameter_max, d),
                  root_length_mean=args.length_mm * MM, seed=args.seed, soil_model=args.soil_model,
                  soil_size=args.soil_size_mm * MM, speed=args.speed, stroke=args.stroke_mm * MM,
                  contact_sfs=args.sfs, imscl=args.imscl, smstep=args.smstep,
                  stabilization_eta=args.eta)


def response(values: dict) -> dict:
    """Calibration response: {config field / ``card.FIELD`` (soil card): value} → maximum blade force (N),
    peak shear stress (Pa)."""
    import tempfile

    cfg = apply_values(Config(vtu=False), values, NAME).validate()
    with tempfile.TemporaryDirectory(prefix="spgfem-lab-") as tmp:
        s = run(cfg, tmp, progress=False)
    r = s["results"]
    return {"max_force_N": r["max_force_N"], "peak_shear_stress_Pa": r["peak_shear_stress_Pa"]}


response.parameters = ["root_count", "root_diameter_median", "seed", "speed", "soil_size", "friction_soil",
                       "friction_roots", "contact_sfs", "bond_fs", "card.CVAL", "card.PHI", "card.GMOD"]
response.responses = ["max_force_N", "peak_shear_stress_Pa"]
