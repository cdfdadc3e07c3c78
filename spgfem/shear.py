"""The in-situ blade shear test of the primary paper (Sections 2.4, 3.2–3.3) — spgfem's main job.

Setup (CONTACT_AND_BOUNDARIES.md, "The in-situ shear test"; ground surface z = 0, z up, stem axis = z):

- composite: inner soil cylinder r = 100 mm, h = 200 mm as SPG particles (``fhwa_soil``, the paper's
  Table 3 inner soil), the stubble (stem ``plastic_kinematic``, eight root levels
  ``isotropic_plastic`` with erosion) as FEM tetrahedra sharing the interface nodes with the soil;
- outer soil across the 2 mm gap (``outer_soil``):
  ``"particles"`` — the paper's hollow box of SPG particles (same material as the inner soil, as in
  the paper's simulation), sides SPC in x and y, non-reflecting outer faces, bottom fixed, with
  particle contact across the gap; ``"rigid"`` — the outer soil's inner face as a fixed rigid
  confining surface (a simplification: the outer soil "mainly plays a fixed role", paper §2.4.2;
  it saves the outer particles, is labelled as such in the summary); ``"none"`` — unconfined;
- soil bottom fixed;
- blade: rigid 65Mn, 100 mm wide, 5 mm thick, 30° single bevel, circular-arc edge (sagitta 10 mm,
  see :mod:`geometry.blade`), its width along x and thickness along y, at y = site offset (site I:
  0, site II: 40 mm), moving in −z at ``speed``. It starts ``clearance`` above the highest material
  under its footprint (site I: above the stem top) and stops when its edge centre reaches
  ``stroke`` below the ground;
- friction (paper Table 2, static): soil–blade 0.313, stubble–blade 0.6 (roots and the stem below
  ground), straw–blade 0.3 (the stem above ground). The rolling-friction coefficients of Table 2 are
  DEM parameters with no meaning for a continuum and are not used.

Measured (the paper's evaluation): vertical blade force F_z (averaged over each output interval
of ``output_every`` = 5 mm of travel) vs blade displacement; cut depth
d = max(0, −z_edge) of the edge centre; shear stress τ = F_z / (w · d) (w = blade width) vs depth;
maximum and mean force; depth of the peak shear stress (taken over d ≥ ``tau_min_depth`` so that
the first millimetres, where τ = F/(w·d) divides by d → 0, do not count).

Quasi-static loading: the real test runs at 120 mm/min. We raise the blade speed (loading-rate
scaling, rate effects off: GAMMAR = 0) and use nodal mass scaling to a target step; both are
reported in the summary with the quasi-static check of :mod:`spgfem.quasistatic`.
"""
from __future__ import annotations

import dataclasses
import json
import numbers
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import UserError

MM = 1e-3
SITES = {"I": 0.0, "II": 40.0 * MM, "soil-only": 0.0}
REAL_SPEED = 120.0 * MM / 60.0   # 120 mm/min (paper §2.4.1), m/s
FRICTION = {"soil": 0.313, "stubble": 0.6, "straw": 0.3}   # paper Table 2, static
PAPER = {  # the primary paper's published results (§3.2, §3.3.2; shared/data/maize_composite.toml [results])
    "soil_only_max_force_measured_N": 200.1,
    "soil_only_max_force_lsdyna_N": 221.61,
    "peak_shear_stress_depth_range_mm": (100.0, 150.0),
    "peak_shear_stress_depth_simulated_mm": 116.0,
}
# The paper's inner-soil particle spacing, m: (π r² h / N)^{1/3} with the 109 327 SPG particles of
# its inner soil (§2.3.3) in the r = 100 mm, h = 200 mm cylinder — 3.859 mm, in the measure of
# SPGOptions.fs_length (h = V^{1/3}); with it FS = 0.3 (ours: the paper gives no FS) holds at the
# paper's resolution, for a particle of the mean volume.
PAPER_PARTICLE_SPACING = (math.pi * (100.0 * MM) ** 2 * (200.0 * MM) / 109_327) ** (1.0 / 3.0)
# The soil mesh size of a refinement band along the cutting plane (ShearConfig.cut_band_size) that
# goes with the length-scaled bond failure at the default and fine presets, m: the sizes of the
# uniform soil meshes with which the length-scaled FS passed the two-speed check (6 mm: 0.9 %, 4 mm:
# 0.6 %; the 8 mm default mesh failed it, 11.9 %), put where the blade cuts. Measured 2026-12-24,
# docs/shear.md, *A refinement band with the length-scaled bond failure*; not the default.
LENGTH_SCALED_CUT_BAND = {"default": 6e-3, "fine": 4e-3}
# The default blade speed v_sim of a case, m/s (docs/shear.md, *The default speed of each case*):
# 0.5 m/s for the cases measured quasi-static at it (E3: KE/IE max ≤ 0.05 with energies every 0.5 mm,
# and the two-speed check within 10 %) — soil only on the default and fine meshes, site II's plane on
# the default mesh — and 0.25 m/s for every other case, where 0.5 m/s failed or was not measured:
# the coarse meshes (soil only KE/IE max 0.066 and its mean force 12.6 % lower at 0.25 m/s; site II
# 0.075), site II's fine mesh (0.055), site I (0.098; its stem cut is rate dependent at 0.5 m/s; 0.25 against
# 0.125 m/s over it: peak 2.3 %, mean 2.5 %, KE/IE max 0.032 / 0.024), other planes (not measured) —
# except site I on the coarse mesh, 0.125 m/s: 0.25 m/s failed there too (KE/IE max 0.053 over the
# first 60 mm of cut; 0.104 at 0.5 m/s), 0.125 m/s passes (0.028; against 0.0625 m/s over the
# first 60 mm of cut peak 4.1 %, mean 3.5 %).
# The cases are the presets with the default model options; a cut band, a length-scaled bond
# failure or another soil size keeps its preset's default (check it with a two-speed study).
DEFAULT_SPEED = 0.5
SLOW_SPEED = 0.25
CASE_SPEEDS = {("soil-only", "default"): DEFAULT_SPEED, ("soil-only", "fine"): DEFAULT_SPEED,
               ("II", "default"): DEFAULT_SPEED, ("I", "coarse"): 0.125}   # (site, resolution) -> m/s; else SLOW_SPEED
RESOLUTIONS = ("tiny", "coarse", "default", "fine")
MAX_STIFFNESS_DAMPING = 0.25   # ShearConfig.stiffness_damping: the top of LS-DYNA's recommended COEF range
BLADE_SURFACE_SIZE = 4.0 * MM   # flat faces; the arc edge's chord error at 4 mm is 0.015 mm (R = 130 mm)
BLADE_SDF_SPACING = 1.0 * MM
BLADE_SDF_BAND = 4.0 * MM       # ≥ half the blade thickness (the tool's inner depth)


def default_speed(site: str, resolution: str = "default", offset: float | None = None) -> float:
    """The default blade speed of a case, m/s: its entry in :data:`CASE_SPEEDS` (0.5 m/s for the
    (site, resolution) pairs measured quasi-static at it, 0.125 m/s for site I's coarse mesh) and
    :data:`SLOW_SPEED` for every other case. A composite case is its cutting plane: ``offset`` (m;
    None: the site's) is matched to the sites' planes (site I's, 0 mm, through the stem: its rate
    dependence lies in the stem cut; site II's, 40 mm), and a plane of neither is SLOW_SPEED (not
    measured). The test preset ``tiny`` runs at DEFAULT_SPEED."""
    if resolution == "tiny":
        return DEFAULT_SPEED
    if site != "soil-only":
        plane = SITES[site] if offset is None else float(offset)
        site = next((name for name, off in SITES.items() if name != "soil-only" and math.isclose(plane, off, abs_tol=1e-9)),
                    None)
    return CASE_SPEEDS.get((site, resolution), SLOW_SPEED)


@dataclass
class ShearConfig:
    """Parameters of one in-situ shear run (SI units). Validated by :meth:`validate`.

    site : "I" (through the stem centre), "II" (40 mm from it), "soil-only" (no stubble) — or set
        ``offset`` (m) for any other cutting plane.
    resolution : mesh preset of :mod:`geometry.mesh` ("tiny" is a test-only preset: coarse soil,
        few roots).
    speed : simulated blade speed v_sim, m/s (> 0; the real test: 0.002 m/s). None (default): the
        case's default speed, :func:`default_speed` — 0.5 m/s for soil only (default and fine
        meshes) and site II (default mesh), measured quasi-static there; 0.125 m/s for site I on
        the coarse mesh, where 0.25 m/s failed; 0.25 m/s for site I's other meshes and every other
        case, where 0.5 m/s failed or was not measured (E3; docs/shear.md, *The default speed of
        each case*). Resolved when the config is made:
        ``dataclasses.replace(cfg, site=...)`` (or ``resolution``, ``offset``) keeps the speed of
        ``cfg``; pass ``speed=None`` with it to take the new case's default.
    stroke : final cut depth of the edge centre below the ground, m.
    clearance : gap between the edge and the highest material under the blade at t = 0, m.
    dt_target : the run's time step after mass scaling, s (None: TSSFAC × the median critical
        step of the inner-soil particles that lie at least soil_size/growth from the stubble, where
        the graded mesh has returned to the soil size — all particles when soil only — so that a
        composite runs near the step of the soil-only mesh of its preset (default mesh: Δt* 9.42e-5
        s at site II, 1.19e-4 s soil only); mass is added only where the
        step is below that: the graded soil around the roots, the root elements and stiff nodes in
        contact with the blade). Before 2026-12-18 the median was taken over all particles, which
        at site II is a root-size step (2.2e-5 s against 1.19e-4 s, 16 678 steps for the stroke).
    stabilization_eta : η of the soil's SPG displacement-smoothing penalty (SPG.md §3), default
        0.05. Measured (soil only, default mesh, 2026-12-18): F_max 224.7 / 175.9 / 142.9 N at
        η = 0.05 / 0.01 / 0, and coarse → default +22.4 % at 0.05 but +1.2 % at 0.01 — yet default
        → fine is +54 % at 0.05 and +46 % at 0.01 (max over the first 111 / 86 mm), so a lower η
        does not converge the force (verification/E4_resolution.py); the composite box uses 0.01
        against its speed dependence (spgfem.lab.composite_box).
    bond_fs : SPG bond failure FS (IDAM 1): mean effective plastic strain of a bond's two particles
        at which it breaks. Not given in the paper; 0.3 is our default (calibration parameter).
        The criterion has no length scale; by our reading it sets much of the soil-only force's
        resolution dependence (measured 2026-12-24, docs/shear.md, *A soil mesh finer than fine*):
        with 0.3 the force rises under refinement until about 0.5 % of the bonds break (332.3 N at
        5.5 mm soil), then falls (195.1 N at 3.5 mm, 160.7 N at 2.5 mm); with 10 (no bond breaks) 4.5 / 3.5 mm give
        510.6 / 598.4 N (rising).
    bond_fs_length : length-scaled bond failure (``SPGOptions.fs_length``, ours, not LS-DYNA's), m:
        bond_fs is the critical strain of particles of size L = bond_fs_length and each soil
        particle's is bond_fs·L/h (h = V⁰^{1/3}); a pair breaks at ½(ε̄p_N h_N + ε̄p_J h_J) ≥
        bond_fs·L, a plastic displacement that does not change with the mesh. None (default): FS
        unscaled, as LS-DYNA's IDAM 1. :data:`PAPER_PARTICLE_SPACING` (3.859 mm, ``--bond-fs-length
        paper``) makes FS = 0.3 hold at the paper's resolution. Allowed [0.5, 50] mm. Measured (soil
        only; docs/shear.md, *Bond failure with a length scale*): with ``paper`` at 0.5 m/s the max
        force is 188.8 / 182.7 / 177.3 N at the default / fine / 3.5 mm soil (default → fine −3.2 %;
        unscaled +36.9 %) and the mean 132.7–137.1 N from 6 to 3.5 mm (2.5 mm: 149.9 N, +9.6 %), but the
        default mesh (FS 0.13 there) is rate dependent: 165.0 N at 0.25 m/s (two-speed peak 11.9 %,
        site II 13.0 %; fine 7.5 %, 195.7 N at 0.25 m/s), so it is not the default. With a 6 mm
        ``cut_band_size`` (:data:`LENGTH_SCALED_CUT_BAND`) that rate dependence goes (1.2 % soil
        only and at site II; default → fine +5.9 % / +2.6 % at 0.5 / 0.25 m/s with a 4 mm band on
        the fine mesh), but site II's KE/IE max is then 0.054 at 0.5 m/s, and the composite's fine
        mesh and site I at 0.25 m/s have not been run with it: still not the default.
    volume_fail : SPG particles whose volume falls to ≤ volume_fail × their initial volume become
        free (:meth:`spgfem.spg.part.SPGPart.check_volumes`; ours, cf. LS-DYNA *CONTROL_SOLID
        PSFAIL), default 0.1, [0, 1), 0 = off. Without it the 0.25 m/s site II run stopped at
        step 7 682: root-size particles crushed between the blade and the roots inverted and
        kicked a neighbour through the blade. A run from before the rule resumes under it (the
        fingerprint leaves the default out), so such a run can be continued past its stop.
    contact_sfs : LS-DYNA SFS, scale of the blade's penalty stiffness k = 0.1·SFS·K·V^{1/3}. Default
        10: under the edge the soil bears about 9c, and the penetration is then
        g/h = 9c/(0.1·SFS·K) — 0.77 of the particle size with SFS = 1 (the force follows the penalty,
        not the soil: coarse, SST 0.5, 152–164 N for COH 60–160 kPa), 0.08 with SFS = 10 (189.5 N at
        COH 68.5 kPa, 274.0 N at 137 kPa).
    contact_sst_factor : contact thickness of the soil particles against the blade, as a fraction of
        each particle's size: SST_i = factor · V_i^{1/3} (LS-DYNA SST; a particle touches the blade at
        distance SST_i/2). 0 = point contact: a blade thinner than the particle spacing then slips
        between particles and the force does not depend on the soil's strength (measured, soil
        only, coarse: 43.8 N at COH 68.5 kPa, 44.6 N at 200 and at 400 kPa; 42 particles yield).
        Default 0.5 (a numerical choice, measured — soil only, max force, 150 mm stroke, with the
        earlier SFS = 1, instantaneous force samples and the Delaunay default mesh): coarse 156.1 N,
        default 174.5 N; factor 1.0 over-widens the cut (coarse 349.7 N, default 396.0 N). The
        error is O(h): SST → 0 with the particle size.
    contact_sst : the same thickness as one absolute length for every soil particle, m (LS-DYNA SST
        proper; None: use contact_sst_factor). With it the contact model stays the same while the
        particles are refined, so that a resolution study measures the discretisation alone.
    contact_vdc : LS-DYNA VDC, viscous damping of the blade contact, % of critical [0, 100] (default 0).
        Measured (soil only, default, bond_fs = 0.1): particles freed by bond failure inside the
        contact zone are shot out by the penalty spring — KE/IE 26.8, internal energy −1.2 J at
        40–60 mm; with VDC = 20 KE/IE 0.137 and the internal energy stays positive (max force
        181.0 N vs 176.3 N). With the default bond_fs = 0.3 almost no bond breaks and VDC = 0.
        It acts on every blade contact group: soil, stubble and straw (until 2026-12-25 on the
        soil's alone). At site II (6 mm band, length-scaled FS, first 30 mm of cut) VDC = 20 moves
        the KE/IE maximum at the brace roots' failure from 0.0567 to 0.0551 (docs/shear.md,
        *Stiffness damping of the stubble*).
    cut_band_size : soil mesh size in a ±10 mm band around the cutting plane, m (None: no band; it
        must lie between the preset's smallest size and the soil size). With the length-scaled
        bond failure a band of :data:`LENGTH_SCALED_CUT_BAND` (6 mm on the default mesh, 4 mm on
        the fine one) removes the default mesh's rate dependence (two-speed peak 1.2 % soil only
        and at site II, against 11.9 % and 13.0 % without it; docs/shear.md, *A refinement band
        with the length-scaled bond failure*; not the default: site II's KE/IE max is then 0.054
        at 0.5 m/s, and the composite's fine mesh and site I at 0.25 m/s have not been run with it). Unscaled
        FS, measured 2026-12-14 (soil only, default mesh): 4 mm band 223.9 N, 2.5 mm band 161.8 N
        — no convergence.
    soil_size : the inner soil's mesh size, m, in place of the resolution preset's (12 / 8 / 5 mm at
        coarse / default / fine; None: the preset's). The soil particles are the mesh nodes, so this
        sets the particle size h and, through the far-field step, the time step (Δt ∝ h); the roots
        and the stem keep the preset's sizes. Allowed [2, 20] mm (at 2 mm the soil alone has about
        5·10⁵ particles: 270 968 at 2.5 mm). For refining the soil beyond the fine preset — a resolution
        study of the soil-only test (docs/shear.md, *A soil mesh finer than fine*).
    tool_visibility : visibility criterion for the blade (:mod:`spgfem.spg.visibility`, our option,
        not LS-DYNA's): at each reference update the SPG neighbour entries whose segment passes
        through the blade are dead, so the soil on its two faces does not interact through the
        steel. Default False: measured on soil only (docs/shear.md, the soil-only resolution
        table) it raises the force (default mesh 224.7 → 345.7 N) and does not remove the
        resolution dependence (coarse / default / fine 339.5 / 345.7 / 269.4 N).
    imscl : mass scaling of the FEM stubble (stem and roots): 0 conventional (lumped added mass, the
        stubble is heavier in translation), 1 selective (LS-DYNA IMSCL; the added mass acts on the
        elements' deformation modes only, :class:`spgfem.mass_scaling.SelectiveMassScaling`).
        Default 1 since 2026-12-18, with the far-field step (``dt_target``): at site II, default
        mesh, that step (8.5e-5 s) needs factors up to 9·10⁶ on the thinnest root elements, 767 kg
        of added mass on a 16 kg model — conventionally lumped it would make the roots the heaviest
        part in translation. Measured on the composite box (seed 1, 25 mm): the same root gain
        within 1 % (76.0 vs 76.5 N) and KE/IE 0.0085 instead of 0.032. Soil only: no effect.
    dynamic_mass_scaling : add lumped mass during the run to the stubble elements whose step falls
        below the target as they are compressed, and to the SPG particles of integration points
        whose step falls below it when their operator rows change (reference updates, bond failure;
        since 2026-12-18, also soil only) (:class:`spgfem.mass_scaling.DynamicMassScaling`,
        LS-DYNA DT2MS < 0). Default on: at site I without it the run diverged at step 556 (the
        deep roots' steps fell 25 % below the fixed one); with it at step 708 (a crushed stem
        element fell below the step between two checks). The summary's mass_scaling reports it.
    root_erosion_strain : erosion of the root elements (*MAT_ADD_EROSION MXEPS, maximum principal
        strain), default 0.5. *MAT_012 has no failure field and the paper gives none: a numerical
        choice that lets the blade cut the roots.
    stem_erosion_strain : the stem's *MAT_003 FS, effective plastic strain at which a stem element
        erodes (0 = off), default 0.1. The paper gives none (its site I data omit the stem cut, §3.2);
        our choice: plant tissue fails a few yield strains past yield (the stem's yield strain is
        SIGY/E = 4.3 %), not at the metal-like 0.5 we tried first. Measured at site I, default mesh
        (2026-12-18): without erosion the blade drove the whole stubble down (about 1 900 N, the
        bearing load 12 MPa × the 5 × 29 mm contact) until a crushed stem element's step fell to
        9e-6 s and the run diverged (step 708); with 0.5 no stem element had eroded after 950 steps
        (40 mm of travel); with 0.1, 111 had by step 1 100, where the blade had cut 32 mm into the
        stem and pushed the stubble down 9.6 mm.
    stiffness_damping : Rayleigh stiffness damping β K of the stem and root parts, as COEF, the
        fraction of critical damping at ω* = 2/Δt* (Δt* the run's critical step after mass scaling):
        β = COEF·Δt* (:class:`spgfem.fem.damping.StiffnessDamping`, after LS-DYNA
        *DAMPING_PART_STIFFNESS; LS-DYNA's own COEF > 0 formulation is not published). A mode of
        frequency ω is damped at ζ = COEF·ω/ω*: the element-scale ringing of the stubble, not its
        slow motion. Default 0 (off); allowed [0, 0.25] (LS-DYNA recommends 0.01–0.25). Damping
        lowers an element's stable step to √(Δt_e² + β²) − β, so the stubble is mass-scaled to the
        undamped step √(Δt*² + 2Δt*β) instead of Δt*, at set-up and during the run (more added mass:
        ×(1 + 2·COEF) where it is scaled). Its work is the ``damping`` energy, not internal energy,
        so it does not lower KE/IE by counting as stored energy. Measured (docs/shear.md,
        *Stiffness damping of the stubble*): it does not lower site II's KE/IE at the brace roots'
        failure, and at site I it lowers it by changing how the stem is cut.
    soil : overrides of the inner-soil card ``maize_inner_soil`` (``fhwa_soil``), LS-DYNA field names
        and SI units, e.g. ``{"COH": 1.2e5, "PHIMAX": 0.5}`` — what a calibration study varies. Outer
        soil particles (``outer_soil = "particles"``) use the same card, as in the paper's simulation;
        the blade contact stiffness follows the overridden bulk modulus.
    output_every : blade travel between two samples of the force record, the VTU series and the
        checkpoint schedule, m (default 5 mm; the force is the mean over the interval).
    energy_every : blade travel between two rows of ``energies.csv``, the samples of the KE/IE
        criterion, m (default 0.5 mm; ``output_every`` must be a whole multiple of it). Before
        2026-12-24 (late) the energies were sampled with the force, every 5 mm, and KE/IE's maximum
        fell between samples: replayed with 0.25 mm, site II's default run has 0.0484 at 45.8 mm of
        travel against 0.0436 sampled, the length-scaled FS with the 6 mm band 0.0567 at 43.0 mm
        against 0.0538.
    """

    site: str = "II"
    offset: float | None = None
    resolution: str = "default"
    speed: float | None = None
    stroke: float = 0.15
    clearance: float = 2.0 * MM
    dt_target: float | None = None
    tssfac: float = 0.9
    outer_soil: str = "rigid"
    nonreflecting: bool = True
    bond_fs: float = 0.3
    bond_fs_length: float | None = None
    volume_fail: float = 0.1
    dilation: float = 1.5
    stabilization_eta: float = 0.05
    kernel_update: str = "updated"
    update_interval: int = 15
    friction_soil: float = FRICTION["soil"]
    friction_stubble: float = FRICTION["stubble"]
    friction_straw: float = FRICTION["straw"]
    root_erosion_strain: float = 0.5
    stem_erosion_strain: float = 0.1
    contact_sfs: float = 10.0
    contact_sst_factor: float = 0.5
    contact_sst: float | None = None
    contact_vdc: float = 0.0
    cut_band_size: float | None = None
    soil_size: float | None = None
    tool_visibility: bool = False
    imscl: int = 1
    dynamic_mass_scaling: bool = True
    damping: float = 0.0
    stiffness_damping: float = 0.0
    output_every: float = 5.0 * MM
    energy_every: float = 0.5 * MM
    checkpoint_every: float = 10.0 * MM
    tau_min_depth: float = 10.0 * MM
    vtu: bool = True
    mesh_cache: str | None = None
    max_steps: int | None = None
    soil: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.speed is None and self.site in SITES and self.resolution in RESOLUTIONS:
            self.speed = default_speed(self.site, self.resolution, self.offset)

    def validate(self) -> "ShearConfig":
        def bad(name, value, allowed):
            raise UserError(f"shear: {name} = {value!r} is outside the allowed range {allowed}")

        if self.site not in SITES:
            raise UserError(f"shear: site = {self.site!r} is not one of {', '.join(SITES)}")
        if self.resolution not in RESOLUTIONS:
            raise UserError(f"shear: resolution = {self.resolution!r} is not one of {', '.join(RESOLUTIONS)}")
        if (not isinstance(self.speed, numbers.Real) or isinstance(self.speed, bool)
                or not (self.speed > 0 and math.isfinite(self.speed))):
            bad("speed", self.speed, "(0, inf) m/s")
        if self.speed > 20.0:
            bad("speed", self.speed, "(0, 20] m/s (faster is no longer a quasi-static shear test)")
        if not (0 < self.stroke <= 0.2):
            bad("stroke", self.stroke, "(0, 0.2] m (the soil is 0.2 m deep)")
        if not (0 < self.clearance <= 0.05):
            bad("clearance", self.clearance, "(0, 0.05] m (the blade must start outside the soil)")
        from geometry.blade import BladeParams

        off = self.blade_offset
        half_t = 0.5 * BladeParams().thickness
        if not (abs(off) + half_t < 100.0 * MM):
            raise UserError(f"shear: blade offset {off * 1e3:g} mm puts the blade outside the composite "
                            f"(|offset| + half thickness must be < 100 mm, the soil radius)")
        if self.outer_soil not in ("particles", "rigid", "none"):
            raise UserError(f"shear: outer_soil = {self.outer_soil!r} is not one of particles, rigid, none")
        if self.dt_target is not None and not (0 < self.dt_target < 1e-2):
            bad("dt_target", self.dt_target, "(0, 0.01) s")
        if not (0 < self.tssfac <= 1):
            bad("tssfac", self.tssfac, "(0, 1]")
        if not (self.bond_fs > 0):
            bad("bond_fs", self.bond_fs, "(0, inf)")
        if self.bond_fs_length is not None and not (0.5 * MM <= self.bond_fs_length <= 50.0 * MM):
            bad("bond_fs_length", self.bond_fs_length, "[0.0005, 0.05] m (None: FS unscaled)")
        if not (0 <= self.volume_fail < 1):
            bad("volume_fail", self.volume_fail, "[0, 1) (0 = off)")
        for name in ("friction_soil", "friction_stubble", "friction_straw"):
            if not (0 <= getattr(self, name) <= 2):
                bad(name, getattr(self, name), "[0, 2]")
        if not (0 < self.contact_sfs <= 1e4):
            bad("contact_sfs", self.contact_sfs, "(0, 1e4]")
        if not (0 <= self.contact_vdc <= 100):
            bad("contact_vdc", self.contact_vdc, "[0, 100] % of critical")
        if self.imscl not in (0, 1):
            bad("imscl", self.imscl, "0 (conventional mass scaling) or 1 (selective)")
        if not isinstance(self.tool_visibility, bool):
            bad("tool_visibility", self.tool_visibility, "true or false")
        if self.tool_visibility and self.kernel_update != "updated":
            raise UserError(f"shear: tool_visibility = true needs kernel_update = 'updated' (got "
                            f"{self.kernel_update!r}: a Lagrangian pattern is never tested again as the blade moves)")
        if not isinstance(self.dynamic_mass_scaling, bool):
            bad("dynamic_mass_scaling", self.dynamic_mass_scaling, "true or false")
        if not (0 <= self.contact_sst_factor <= 2):
            bad("contact_sst_factor", self.contact_sst_factor, "[0, 2]")
        if self.contact_sst is not None and not (0 <= self.contact_sst <= 0.02):
            bad("contact_sst", self.contact_sst, "[0, 0.02] m")
        if self.soil_size is not None and not (2.0 * MM <= self.soil_size <= 20.0 * MM):
            bad("soil_size", self.soil_size, "[0.002, 0.02] m (None: the resolution preset's)")
        from geometry.mesh import MeshError

        try:   # the mesh parameters this config sets (cut_band_size's range is the preset's), before any work
            composite_params(self).validate()
        except MeshError as exc:
            raise UserError(f"shear: {self.mesh_label} mesh: {exc}") from None
        if not (self.root_erosion_strain > 0):
            bad("root_erosion_strain", self.root_erosion_strain, "(0, inf)")
        if not (self.stem_erosion_strain >= 0 and math.isfinite(self.stem_erosion_strain)):
            bad("stem_erosion_strain", self.stem_erosion_strain, "[0, inf) (0 = no erosion)")
        if not (0 < self.output_every <= self.stroke):
            bad("output_every", self.output_every, f"(0, stroke = {self.stroke:g}] m")
        ratio = self.output_every / self.energy_every if self.energy_every > 0 else math.nan
        if not (self.energy_every > 0 and round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-12 * ratio):
            bad("energy_every", self.energy_every,
                f"(0, output_every = {self.output_every:g}] m with output_every a whole multiple of it")
        if not (0 < self.checkpoint_every):
            bad("checkpoint_every", self.checkpoint_every, "(0, inf) m")
        if self.damping < 0:
            bad("damping", self.damping, "[0, inf) 1/s")
        if not (0 <= self.stiffness_damping <= MAX_STIFFNESS_DAMPING):
            bad("stiffness_damping", self.stiffness_damping,
                f"[0, {MAX_STIFFNESS_DAMPING:g}] (COEF, fraction of critical at 2/Δt*)")
        if self.stiffness_damping > 0 and not self.stubble:
            raise UserError("shear: stiffness_damping acts on the stem and roots; soil only has none")
        self.soil_card()
        if self.max_steps is not None and self.max_steps < 1:
            bad("max_steps", self.max_steps, "[1, inf)")
        return self

    def soil_card(self) -> dict:
        """The inner-soil card with :attr:`soil` applied, validated (UserError names the field)."""
        import materials

        if not isinstance(self.soil, dict):
            raise UserError(f"shear: soil = {self.soil!r} must be a table of card fields, e.g. {{COH = 1e5}}")
        card = _card("maize_inner_soil")
        for name, value in self.soil.items():
            if name in ("model", "source"):
                raise UserError(f"shear: soil.{name} cannot be overridden (the inner soil is {card['model']})")
            if name not in card:
                import difflib

                close = difflib.get_close_matches(name, [k for k in card if k not in ("model", "source")], n=1)
                raise UserError(f"shear: soil.{name} is not a field of the inner-soil card ({card['model']})"
                                + (f"; did you mean {close[0]!r}?" if close else ""))
            try:
                card[name] = float(value)
            except (TypeError, ValueError):
                raise UserError(f"shear: soil.{name} = {value!r} is not a number") from None
        try:
            materials.get(card["model"]).validate(card)
        except materials.MaterialCardError as exc:
            raise UserError(f"shear: soil card: {exc}") from None
        return card

    @property
    def blade_offset(self) -> float:
        return SITES[self.site] if self.offset is None else float(self.offset)

    @property
    def speed_is_default(self) -> bool:
        """Whether the blade speed is the case's default (:func:`default_speed`)."""
        return self.speed == default_speed(self.site, self.resolution, self.offset)

    @property
    def mesh_label(self) -> str:
        """The mesh in words: the preset, and the soil size when set in place of the preset's."""
        return self.resolution + ("" if self.soil_size is None else f", soil {self.soil_size * 1e3:g} mm")

    @property
    def stubble(self) -> bool:
        return self.site != "soil-only"

    def echo(self) -> dict:
        d = dataclasses.asdict(self)
        d["blade_offset"] = self.blade_offset
        return d

    def fingerprint_inputs(self) -> dict:
        """Inputs that define the physics (a resume must match them; output/limits excluded)."""
        d = self.echo()
        for k in ("vtu", "output_every", "energy_every", "checkpoint_every", "max_steps", "mesh_cache"):
            d.pop(k)
        if d.get("contact_sst") is None:  # added later: unset, runs and checkpoints from before still match
            d.pop("contact_sst", None)
        if d.get("soil_size") is None:    # added later, as contact_sst
            d.pop("soil_size", None)
        if d.get("bond_fs_length") is None:   # added later, as contact_sst
            d.pop("bond_fs_length", None)
        if d.get("volume_fail") == 0.1:  # added later: runs and checkpoints from before resume under the rule
            d.pop("volume_fail")
        if not d.get("stiffness_damping"):  # added later, as contact_sst
            d.pop("stiffness_damping", None)
        if d.get("contact_vdc"):   # since 2026-12-25 on every blade contact group, with the damped contact step
            d["contact_vdc_rule"] = 2
        if not d.get("tool_visibility"):  # added later, as contact_sst
            d.pop("tool_visibility", None)
        if d.get("imscl") == 0 or not self.stubble:  # added later, as contact_sst; no FEM part when soil only
            d.pop("imscl", None)
        if not self.stubble:
            d.pop("stem_erosion_strain", None)         # added later; no stem when soil only
            if d.get("dynamic_mass_scaling"):          # soil only had no dynamic scaling before 2026-12-18:
                d.pop("dynamic_mass_scaling")          # its runs resume under the SPG rule (as volume_fail)
        return d


# ---------------------------------------------------------------------------------------------
def composite_params(cfg: ShearConfig):
    """The :class:`geometry.mesh.CompositeParams` of a run."""
    from geometry.mesh import CompositeParams

    kw = dict(stubble=cfg.stubble, outer=(cfg.outer_soil == "particles"))
    if cfg.cut_band_size is not None:
        kw.update(cut_band_size=cfg.cut_band_size, cut_band_y=cfg.blade_offset)
    if cfg.resolution == "tiny":
        kw.update(resolution="coarse", soil_size=16.0 * MM, levels=(1, 2, 3), max_roots_per_level=4,
                  stem_size=9.0 * MM, root_size_max=5.0 * MM, growth=0.8)
    else:
        kw["resolution"] = cfg.resolution
    if cfg.soil_size is not None:
        kw["soil_size"] = cfg.soil_size
    return CompositeParams(**kw)


def _card(name: str, **override) -> dict:
    import materials.library as lib

    card = dict(lib.load(name))
    card.update(override)
    return card


@dataclass
class ShearModel:
    """Everything a shear run is made of (built by :func:`build`)."""

    cfg: ShearConfig
    mesh: object
    model: object
    providers: list
    constraints: list
    blade: object
    edge_z0: float
    mass_scaling: object | None
    info: dict = field(default_factory=dict)


def build(cfg: ShearConfig) -> ShearModel:
    """Mesh, model, force providers and constraints of an in-situ shear run."""
    import materials

    from geometry.blade import BladeParams, blade_surface
    from geometry.mesh import build as build_mesh

    from .contact import ContactGroup, RigidTool, sdf_from_triangles, surface_nodes
    from .fem import FEMOptions, FEMPart
    from .fem.coupling import check_interfaces
    from .model import Model, morton_permutation, renumber
    from .providers import FixedComponents
    from .spg import SPGOptions, SPGPart

    cfg.validate()
    t0 = time.perf_counter()
    params = composite_params(cfg)
    mesh = build_mesh(params, cache_dir=cfg.mesh_cache) if cfg.mesh_cache else build_mesh(params)
    t_mesh = time.perf_counter() - t0

    soil_card = cfg.soil_card()
    parts = {}
    for name, (ctype, conn) in mesh.parts.items():
        if name in ("inner_soil", "outer_soil"):
            parts[name] = dict(kind="spg", cell_type=ctype, cells=conn, material=soil_card)
        elif name == "stem":
            parts[name] = dict(kind="fem", cell_type=ctype, cells=conn, material=_card("maize_stem", FS=cfg.stem_erosion_strain))
        elif name.startswith("root_level_"):
            card = _card(f"maize_{name}")
            card["erosion"] = {"MXEPS": cfg.root_erosion_strain}
            parts[name] = dict(kind="fem", cell_type=ctype, cells=conn, material=card)
        else:
            raise UserError(f"shear: unexpected mesh part {name!r}")
    # a local node numbering (gmsh's is not): the particle and element gathers run faster; the
    # Morton order beats reverse Cuthill–McKee by 16 % a step here (model.morton_permutation)
    nodes, cellsets, _, faces, _ = renumber(mesh.nodes, {k: (v["cell_type"], v["cells"]) for k, v in parts.items()},
                                            face_sets=mesh.face_sets, perm=morton_permutation(mesh.nodes))
    for k, (_, conn) in cellsets.items():
        parts[k]["cells"] = conn
    model = Model.from_arrays(nodes, parts, face_sets=faces)
    if cfg.stubble:
        check_interfaces(model)

    spg_opts = SPGOptions(dilation=cfg.dilation, stabilization_eta=cfg.stabilization_eta,
                          kernel_update=cfg.kernel_update, update_interval=cfg.update_interval,
                          bond_failure=1, fs=cfg.bond_fs, volume_fail=cfg.volume_fail,
                          fs_length=cfg.bond_fs_length or 0.0)
    providers = []
    spg_parts = {}
    for name, p in model.parts.items():
        if p.kind == "spg":
            prov = SPGPart(model.X, p.node_ids, p.cells, p.cell_type, p.material, options=spg_opts, name=name)
            spg_parts[name] = prov
            providers.append(prov)
        else:
            # an element the blade crushes to zero volume is eroded (LS-DYNA ERODE = 1), not fatal
            providers.append(FEMPart(model.X, p.cells, p.cell_type, p.material, name=name,
                                     options=FEMOptions(on_inversion="erode")))

    # ---- blade: SDF in its body frame, placed above the highest material under its footprint
    bp = BladeParams(mesh_size=BLADE_SURFACE_SIZE)
    surf = blade_surface(bp)
    off = cfg.blade_offset
    X = model.X
    margin = 3.0 * MM
    under = (np.abs(X[:, 0]) <= bp.width / 2 + margin) & (np.abs(X[:, 1] - off) <= bp.thickness / 2 + margin)
    top = float(X[under, 2].max()) if under.any() else 0.0
    # soil particles' contact thickness SST_i = factor · V_i^{1/3} (0: point contact)
    sst_soil = None
    half_sst_max = 0.0
    if "inner_soil" in model.parts and cfg.contact_sst is not None:
        if cfg.contact_sst > 0:
            sst_soil = np.full(len(X), float(cfg.contact_sst))
            half_sst_max = 0.5 * float(cfg.contact_sst)
    elif "inner_soil" in model.parts and cfg.contact_sst_factor > 0:
        sst_soil = cfg.contact_sst_factor * np.cbrt(model.nodal_volume("inner_soil"))
        half_sst_max = 0.5 * float(sst_soil[model.parts["inner_soil"].node_ids].max())
    edge_z0 = top + cfg.clearance + half_sst_max
    # body frame = world frame at t = 0: the blade surface placed at the site, edge centre at edge_z0;
    # the field must reach SST/2 outside the blade (grid margin and narrow band)
    reach_out = max(BLADE_SDF_BAND, half_sst_max + 2.0 * BLADE_SDF_SPACING)
    grid = sdf_from_triangles(surf.vertices + np.array([0.0, off, edge_z0]), surf.triangles,
                              spacing=BLADE_SDF_SPACING, band=reach_out, margin=reach_out + BLADE_SDF_SPACING)

    # contact candidates: nodes the blade can reach (its footprint ± a margin along its travel)
    reach = ((np.abs(X[:, 0]) <= bp.width / 2 + 10 * MM + half_sst_max)
             & (np.abs(X[:, 1] - off) <= bp.thickness / 2 + 10 * MM + half_sst_max))
    groups = []
    taken = np.zeros(model.n_nodes, dtype=bool)
    K_soil = materials.get(soil_card["model"]).bulk_modulus(soil_card)
    if "inner_soil" in model.parts:
        vol = model.nodal_volume("inner_soil")
        ids = model.parts["inner_soil"].node_ids
        ids = ids[reach[ids]]
        taken[ids] = True
        groups.append(ContactGroup("soil", ids, K_soil, vol[ids], fs=cfg.friction_soil, sfs=cfg.contact_sfs,
                                   vdc=cfg.contact_vdc, sst=0.0 if sst_soil is None else sst_soil[ids]))
    stubble_names = [n for n, p in model.parts.items() if p.kind == "fem"]
    if stubble_names:
        vol = np.zeros(model.n_nodes)
        Kn = np.zeros(model.n_nodes)
        surf = []
        for n in stubble_names:
            p = model.parts[n]
            v = model.nodal_volume(n)
            vol += v
            K = materials.get(p.material["model"]).bulk_modulus(p.material)
            s = surface_nodes(p.cells, p.cell_type)
            Kn[s] = np.maximum(Kn[s], K)
            surf.append(s)
        surf = np.unique(np.concatenate(surf))
        surf = surf[reach[surf] & ~taken[surf]]
        above = X[surf, 2] > 0.0
        if (~above).any():
            groups.append(ContactGroup("stubble", surf[~above], Kn[surf[~above]], vol[surf[~above]],
                                       fs=cfg.friction_stubble, sfs=cfg.contact_sfs, vdc=cfg.contact_vdc))
        if above.any():
            groups.append(ContactGroup("straw", surf[above], Kn[surf[above]], vol[surf[above]],
                                       fs=cfg.friction_straw, sfs=cfg.contact_sfs, vdc=cfg.contact_vdc))
    # the blade force split by what it presses on (co-nodes count as stubble): the stem's share marks
    # the stem cut, which the paper left out of its site I data (§3.2)
    force_parts = {}
    if "stem" in model.parts:
        force_parts["stem"] = model.parts["stem"].node_ids
    roots = [model.parts[n].node_ids for n in stubble_names if n != "stem"]
    if roots:
        force_parts["roots"] = np.concatenate(roots)
    if "inner_soil" in model.parts:
        force_parts["soil"] = model.parts["inner_soil"].node_ids
    blade = RigidTool(grid, groups, velocity=(0.0, 0.0, -cfg.speed), name="blade", force_parts=force_parts)
    providers.append(blade)
    if cfg.tool_visibility:
        for part in spg_parts.values():
            part.set_occluders([blade])

    # ---- boundaries
    constraints = []
    bottom = [model.node_sets[s] for s in ("soil_bottom", "outer_bottom") if s in model.node_sets]
    constraints.append(FixedComponents(np.unique(np.concatenate(bottom)), (0, 1, 2), name="fixed_bottom"))
    info = {"outer_soil": cfg.outer_soil}
    if cfg.bond_fs_length is not None:   # the critical strains the length scaling gives, per SPG part
        info["bond_fs"] = {name: {q: float(f(prov.bond_fs())) for q, f in
                                  (("min", np.min), ("median", np.median), ("max", np.max))}
                           for name, prov in spg_parts.items()}
    if cfg.outer_soil == "particles":
        from .boundaries import NonReflecting
        from .contact import ParticleContact, ParticleGroup

        constraints.append(FixedComponents(model.node_sets["outer_sides"], (0, 1), name="spc_outer_sides"))
        if cfg.nonreflecting:
            ctype, conn = model.face_sets["outer_sides"]
            providers.append(NonReflecting.from_card(X, ctype, conn, soil_card, inside_point=(0.0, 0.0, -0.1),
                                                     name="non_reflecting"))
        inner = spg_parts["inner_soil"]
        a_ids = model.node_sets["soil_side"]
        b_ids = model.node_sets["outer_inner"]
        gap = params.gap
        # contact spheres of radius ~gap/2 so that the gap closes before the particles touch
        # (the ½V^{1/3} spheres of 7–10 mm particles would overlap across the 2 mm gap at t = 0)
        r = 0.5 * gap
        Ein = 9 * inner.K_bulk * inner.G_shear / (3 * inner.K_bulk + inner.G_shear)
        providers.append(ParticleContact([ParticleGroup("inner_side", a_ids, (2 * r) ** 3, Ein),
                                          ParticleGroup("outer_inner", b_ids, (2 * r) ** 3, Ein)],
                                         fs=cfg.friction_soil, name="gap_contact"))
        info["gap_contact_radius"] = r
    elif cfg.outer_soil == "rigid":
        R_in = params.soil_radius + params.gap
        wall = _confining_wall_sdf(R_in, params.soil_height)
        side = model.node_sets["soil_side"]
        vol = model.nodal_volume("inner_soil")
        providers.append(RigidTool(wall, [ContactGroup("soil_side", side, K_soil, vol[side],
                                                       fs=cfg.friction_soil)], name="outer_wall"))
        info["outer_wall_radius"] = R_in

    # ---- mass scaling to the target step (SPG particles per node, FEM elements, tool contact nodes)
    far = model.node_sets.get("interface") if cfg.stubble else None
    ms = _mass_scaling(cfg, model, providers, spg_parts, reach, imscl=cfg.imscl, far_from=far,
                       far_distance=params.size("soil_size") / params.size("growth"),
                       dynamic=cfg.dynamic_mass_scaling, stiffness_damping=cfg.stiffness_damping)
    if cfg.stiffness_damping > 0:   # β = COEF·Δt*, each provider right after its part (it reads its kinematics)
        from .fem.damping import StiffnessDamping

        beta = ms.report["stiffness_damping_beta"]   # COEF·Δt*, the stubble scaled to its damped step
        with_damping = []
        for p in providers:
            with_damping.append(p)
            if isinstance(p, FEMPart):
                with_damping.append(StiffnessDamping(p, beta))
        providers[:] = with_damping
        info["stiffness_damping"] = {"COEF": cfg.stiffness_damping, "beta_s": beta,
                                     "stubble_target_dt": ms.report["stubble_target_dt"],
                                     "parts": [p.name for p in providers if isinstance(p, FEMPart)]}
    info.update({"mesh_seconds": t_mesh, "build_seconds": time.perf_counter() - t0,
                 "mesh_quality": mesh.quality, "blade_start_edge_z": edge_z0, "highest_material_z": top,
                 "contact_groups": {g.name: int(np.size(g.node_ids)) for g in groups}})
    return ShearModel(cfg=cfg, mesh=mesh, model=model, providers=providers, constraints=constraints,
                      blade=blade, edge_z0=edge_z0, mass_scaling=ms, info=info)


@dataclass
class MassScalingPlan:
    """Added mass and the fixed step of a mass-scaled run (see :func:`_mass_scaling`)."""

    added_mass: np.ndarray
    dt_target: float
    tssfac: float
    report: dict
    selective: object | None = None   # SelectiveMassScaling of the IMSCL = 1 parts
    dynamic: object | None = None     # DynamicMassScaling of the FEM parts and SPG particles during the run

    def simulation_kwargs(self) -> dict:
        # the providers' stable_dt do not know the added SPG/contact mass, so the step is fixed here
        # after the bound was checked node by node / element by element
        kw = {"added_mass": self.added_mass, "dt": self.tssfac * self.dt_target, "allow_unstable_dt": True,
              "tssfac": self.tssfac}
        if self.selective is not None:
            kw["selective_mass"] = self.selective
        if self.dynamic is not None:
            kw["dynamic_mass"] = self.dynamic
        return kw

    def summary(self) -> dict:
        out = dict(self.report, dt=self.tssfac * self.dt_target, tssfac=self.tssfac)
        if self.selective is not None:  # after the Simulation lumped the constrained elements back
            out.update(self.selective.summary())
            out["translational_added"] = float(self.added_mass.sum()) + self.selective.lumped_back
        if self.dynamic is not None:
            out.update(self.dynamic.summary())
        return out


def _mass_scaling(cfg, model, providers, spg_parts, region, imscl: int = 0, far_from=None,
                  far_distance: float = 0.0, dynamic: bool = False,
                  stiffness_damping: float = 0.0) -> MassScalingPlan:
    """Mass scaling to the critical step Δt* (before TSSFAC), :mod:`spgfem.mass_scaling`.

    Critical steps: SPG particles ℓ_I/c (:func:`spgfem.quasistatic.provider_node_dt`), FEM elements
    their own ``dt_el``, and every node in contact with a rigid tool 2√(m_I/k_I) with k_I the
    bulk-modulus penalty term (the mass term is scaled to the step by construction). Default Δt*:
    the median particle step of the inner soil — with ``far_from`` (node ids, the stubble's interface)
    of its particles at least ``far_distance`` from those nodes, where the graded mesh has returned
    to the soil size (:func:`_far_field`). Particles and contact nodes get lumped added mass;
    the FEM elements too with ``imscl = 0``, with ``imscl = 1`` (LS-DYNA *CONTROL_TIMESTEP IMSCL)
    selective mass scaling that leaves their translational mass physical
    (:class:`spgfem.mass_scaling.SelectiveMassScaling`). ``total_added`` counts both kinds;
    ``selective_added`` the part not in translation. ``dynamic``: during the run, lumped mass is
    added to the FEM elements whose step falls below Δt* as they deform
    (:class:`spgfem.mass_scaling.DynamicMassScaling`). ``stiffness_damping``: COEF of the FEM parts'
    stiffness damping (β = COEF·Δt*); they are then scaled to √(Δt*² + 2Δt*β), whose damped step
    is Δt* (:func:`spgfem.fem.damping.undamped_step_for`).
    """
    from .contact import RigidTool
    from .fem import FEMPart
    from .fem.damping import beta_from_critical_fraction, undamped_step_for
    from .integrator import new_state
    from .mass_scaling import DynamicMassScaling, SelectiveMassScaling, added_mass_for_dt, combine_reports
    from .quasistatic import provider_node_dt

    if imscl not in (0, 1):
        raise UserError(f"IMSCL = {imscl!r} is outside the allowed values 0 (conventional) and 1 (selective mass scaling)")

    state = new_state(model.X)
    mass = np.zeros(model.n_nodes)
    for p in providers:
        p.add_mass(mass)
    nodal = []
    soil_dt = None
    for name, prov in spg_parts.items():
        d = provider_node_dt(prov, state, np.empty(model.n_nodes))
        ids = prov.node_ids
        nodal.append((ids, d[ids], prov.rho * prov.V_init))
        if name == "inner_soil":
            soil_dt = d[ids]
    for p in providers:
        if isinstance(p, RigidTool):   # their steps, damped by VDC (RigidTool.node_steps)
            m = mass[p.ids]
            nodal.append((p.ids, p.node_steps(m), m))
    if cfg.dt_target is not None:
        target = cfg.dt_target / cfg.tssfac
    else:
        target = float(np.median(_far_field(soil_dt, model, spg_parts, far_from, far_distance)))
    fem_parts = [p for p in providers if isinstance(p, FEMPart)]
    all_fem = list(fem_parts)
    # under stiffness damping β an element's stable step is √(Δt_e² + β²) − β: lift the stubble to
    # the undamped step whose damped step is Δt* (spgfem.fem.damping)
    beta = beta_from_critical_fraction(stiffness_damping, target) if all_fem else 0.0
    fem_target = undamped_step_for(target, beta) if beta > 0.0 else target
    selective = None
    if imscl == 1 and fem_parts:
        selective, srep = SelectiveMassScaling.for_dt(fem_target, model.n_nodes, fem_parts)
        fem_parts = []
    added, report = added_mass_for_dt(target, model.n_nodes, fem_parts=fem_parts, nodal=nodal,
                                      fem_target_dt=fem_target)
    dyn = None
    if dynamic and (all_fem or spg_parts):
        dyn = DynamicMassScaling(target, all_fem, selective_parts=all_fem if selective is not None else (),
                                 exact_steps=selective.element_steps if selective is not None else None,
                                 spg_parts=list(spg_parts.values()), fem_target_dt=fem_target)
    if selective is not None:
        report = combine_reports(report, srep)
    if beta > 0.0:
        report.update({"stiffness_damping_beta": beta, "stubble_target_dt": fem_target})
    reg = np.asarray(region, dtype=bool)
    phys = float(mass.sum())
    in_region = float(added[reg].sum())
    if selective is not None:
        in_region += float(selective.dm[reg[selective.cells].all(axis=1)].sum())
    report.update({"imscl": int(imscl), "physical_mass": phys,
                   "added_fraction_of_model": report["total_added"] / phys,
                   "added_mass_in_blade_region": in_region,
                   "region_fraction_of_added": in_region / report["total_added"] if report["total_added"] > 0 else 0.0})
    return MassScalingPlan(added, target, cfg.tssfac, report, selective, dyn)


FAR_FIELD_MIN_PARTICLES = 100
"""Fewest far-field particles :func:`_far_field` takes a median over; with fewer, all particles."""


def _far_field(soil_dt: np.ndarray, model, spg_parts, far_from, far_distance: float) -> np.ndarray:
    """Critical steps of the inner-soil particles at least ``far_distance`` (m) from every node of
    ``far_from``; all of them when ``far_from`` is None or fewer than
    :data:`FAR_FIELD_MIN_PARTICLES` particles are that far.

    The composite's soil is graded down to the root size at the interface; the median over all
    particles is then a root-size step (site II, default mesh: 2.2e-5 s, 16 678 steps for the stroke),
    while the median of the far field is a soil-size step (9.42e-5 s; the soil-only mesh of the same
    preset: 1.19e-4 s). Until 2026-12-24 the far field needed 1 % of the particles: the coarse preset
    has 912 of its 131 406 (0.69 %) beyond its 15 mm, so it fell back to the all-particle median,
    2.27e-5 s against the far field's 1.33e-4 s — the coarse site II run took about 16 000 steps,
    more than the default's 3 912 (site II, measured 2026-12-24; tiny 1 128 of 24 013, default
    2 382 of 108 419).
    """
    if far_from is None or np.size(far_from) == 0:
        return soil_dt
    from scipy.spatial import cKDTree

    ids = spg_parts["inner_soil"].node_ids
    dist, _ = cKDTree(model.X[np.asarray(far_from)]).query(model.X[ids], k=1)
    far = dist >= far_distance
    return soil_dt[far] if far.sum() >= FAR_FIELD_MIN_PARTICLES else soil_dt


def _confining_wall_sdf(radius: float, height: float, spacing: float = 2.0 * MM):
    """SDF of the region OUTSIDE a vertical cylinder r = radius (the soil is inside): φ = radius − r."""
    from .contact import SDFGrid

    pad = 12.0 * MM
    R = radius + pad
    n_xy = int(math.ceil(2 * R / spacing)) + 1
    zs = np.linspace(-height - pad, pad, int(math.ceil((height + 2 * pad) / spacing)) + 1)
    xs = np.linspace(-R, R, n_xy)
    Xg, Yg = np.meshgrid(xs, xs, indexing="ij")
    phi2 = radius - np.hypot(Xg, Yg)
    values = np.repeat(phi2[:, :, None], zs.size, axis=2)
    return SDFGrid(np.array([-R, -R, zs[0]]), np.array([xs[1] - xs[0], xs[1] - xs[0], zs[1] - zs[0]]),
                   values, check_boundary=False)


# ---------------------------------------------------------------------------------------------
def cut_depth(edge_z0: float, travel: float) -> float:
    """Depth of the blade edge below the ground (z = 0), m: max(0, s − z₀) for the travel s and
    the edge's start height z₀ (the edge moves straight down)."""
    return max(0.0, travel - edge_z0)


@dataclass
class ShearRecord:
    """Blade measurements at the output steps. ``force`` is the vertical blade force averaged over
    the output interval (:meth:`RigidTool.mean_reaction`, a box filter over ``output_every`` of
    travel — the per-step contact force of an explicit run is noisy, and the maximum of a few
    instantaneous samples of it is a lottery); depth and shear stress τ = F/(w·d) at the sample.
    ``force_soil``, ``force_stem``, ``force_roots``: the same vertical force split by the part of the
    nodes the blade presses on (:meth:`RigidTool.mean_part_reaction`; a node shared by soil and
    stubble counts as stubble, a stem–root node as stem); they sum to ``force``."""

    time: list = field(default_factory=list)
    displacement: list = field(default_factory=list)
    force: list = field(default_factory=list)
    depth: list = field(default_factory=list)
    shear_stress: list = field(default_factory=list)
    force_soil: list = field(default_factory=list)
    force_stem: list = field(default_factory=list)
    force_roots: list = field(default_factory=list)

    COLUMNS = ("time_s", "blade_displacement_m", "vertical_force_N", "cut_depth_m", "shear_stress_Pa",
               "force_on_soil_N", "force_on_stem_N", "force_on_roots_N")

    def add(self, t, disp, force, depth, width, parts: dict | None = None):
        self.time.append(t)
        self.displacement.append(disp)
        self.force.append(force)
        self.depth.append(depth)
        self.shear_stress.append(force / (width * depth) if depth > 0 else 0.0)
        parts = parts or {}
        self.force_soil.append(float(parts.get("soil", 0.0)))
        self.force_stem.append(float(parts.get("stem", 0.0)))
        self.force_roots.append(float(parts.get("roots", 0.0)))

    def arrays(self):
        return {k: np.asarray(v, float) for k, v in dataclasses.asdict(self).items()}

    def write_csv(self, path: Path) -> Path:
        a = self.arrays()
        with open(path, "w") as fh:
            fh.write(",".join(self.COLUMNS) + "\n")
            for row in zip(*(a[f.name] for f in dataclasses.fields(self))):
                fh.write(",".join(repr(float(x)) for x in row) + "\n")
        return path

    @classmethod
    def read_csv(cls, path: Path) -> "ShearRecord":
        """Reads :meth:`write_csv`'s file; one written before the part split (five columns) gets
        NaN part forces."""
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        names = [f.name for f in dataclasses.fields(cls)]
        if data.shape[0] and data.shape[1] not in (5, len(names)):
            raise UserError(f"{path}: {data.shape[1]} columns, expected {len(names)} ({', '.join(cls.COLUMNS)})")
        rec = cls()
        for row in data:
            for j, name in enumerate(names):
                getattr(rec, name).append(float(row[j]) if j < row.size else math.nan)
        return rec


STEM_SHARE = 0.05   # a sample is part of the stem cut while the stem carries ≥ 5 % of the blade force


def stem_cut_until(rec: ShearRecord, share: float = STEM_SHARE) -> float:
    """Time of the last sample in which the stem carries at least ``share`` of the vertical blade
    force (s); −inf when it never does (soil only, site II) or the record has no part split."""
    a = rec.arrays()
    if a["force"].size == 0:
        return -math.inf
    with np.errstate(invalid="ignore"):
        stem = np.abs(a["force_stem"]) >= share * np.abs(a["force"])
    stem &= np.abs(a["force_stem"]) > 0.0
    return float(a["time"][stem].max()) if stem.any() else -math.inf


def analyse(rec: ShearRecord, tau_min_depth: float) -> dict:
    """Maximum force (whole stroke, and below the ground only), mean force (over the cut, d > 0),
    peak shear stress and its depth, and the blade force's split by part.

    ``max_force_below_ground_N`` leaves out the blade's travel above the ground — at site I the
    stem's above-ground cut, which the paper omitted from its site I data (§3.2: the stems' lengths
    above ground differed). ``peak_shear_stress_after_stem_Pa`` and its depth leave out every sample
    up to the last one in which the stem carries ≥ :data:`STEM_SHARE` of the force
    (:func:`stem_cut_until`): "the data from stem cutting was omitted when processing the data at
    site I" (§3.2) read as the whole stem cut, the part below the ground included; NaN when the stem
    carries that share to the end of the stroke; ``stem_cut_until_depth_m`` is the cut depth of that
    last sample (None when the stem never carries the share, NaN for a record without the part split).
    ``peak_shear_stress_without_stem_Pa`` and its depth
    are the other reading, the stem's share subtracted from every sample: the peak over d ≥
    ``tau_min_depth`` of τ′ = (F − F_stem)/(w·d) = τ·(F − F_stem)/F, the force the blade needs for the
    soil and the roots alone. Where the blade never touches the stem all three peaks agree.
    ``max_force_depth_m`` is the cut depth of the largest force below the ground: where the peak of
    a shear stress F/A over a constant area A would lie (the usual direct-shear stress; the spec's τ
    divides by the current depth)."""
    a = rec.arrays()
    cut = a["depth"] > 0
    out = {"max_force_N": float(a["force"].max()) if a["force"].size else math.nan,
           "max_force_below_ground_N": float(a["force"][cut].max()) if cut.any() else math.nan,
           "max_force_depth_m": float(a["depth"][cut][np.argmax(a["force"][cut])]) if cut.any() else math.nan,
           "mean_force_N": float(a["force"][cut].mean()) if cut.any() else math.nan,
           "final_depth_m": float(a["depth"].max()) if a["depth"].size else 0.0}
    for part in ("soil", "stem", "roots"):
        f = a[f"force_{part}"]
        out[f"max_force_on_{part}_N"] = float(np.nanmax(f)) if f.size and np.isfinite(f).any() else math.nan

    def peak(sel, key, tau=a["shear_stress"]):
        if sel.any():
            k = int(np.argmax(np.where(sel, tau, -np.inf)))
            out.update({f"{key}_Pa": float(tau[k]), f"{key}_depth_m": float(a["depth"][k])})
        else:
            out.update({f"{key}_Pa": math.nan, f"{key}_depth_m": math.nan})

    sel = a["depth"] >= tau_min_depth
    peak(sel, "peak_shear_stress")
    t_stem = stem_cut_until(rec)
    if a["force"].size and not np.isfinite(a["force_stem"]).all():
        peak(np.zeros_like(sel), "peak_shear_stress_after_stem")   # record without the part split
        peak(np.zeros_like(sel), "peak_shear_stress_without_stem")
        out["stem_cut_until_depth_m"] = math.nan
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            tau_no_stem = np.where(a["force"] != 0.0, a["shear_stress"] * (a["force"] - a["force_stem"]) / a["force"], 0.0)
        peak(sel, "peak_shear_stress_without_stem", tau_no_stem)
        peak(sel & (a["time"] > t_stem), "peak_shear_stress_after_stem")
        out["stem_cut_until_depth_m"] = (float(a["depth"][a["time"] <= t_stem].max()) if math.isfinite(t_stem)
                                         else None)
    return out


def blade_force_parts(out_dir: Path | str, min_depth: float = 20.0 * MM) -> dict:
    """The blade's vertical force split into friction and the rest, from a run's ``energies.csv``.

    F_z = F_fric,z + F_n,z: ``blade.friction_force_z`` is the reaction of the tangential (Coulomb)
    contact forces, −Σ f_t,z; the rest, F − F_fric, is that of the normal (penalty) forces — the
    edge's bearing, and the faces' pressure where they are not vertical. ``blade.normal_force_sum``
    = Σ |f_n| also counts the faces' pressure, which the two faces cancel in the reaction; it is
    the squeeze the friction acts on. Averaged over the history rows whose cut depth (edge below
    the ground, from ``blade.disp_z`` and the summary's ``blade_start_edge_z``) is ≥ ``min_depth``
    (default 20 mm: past the entry), N; ``friction_share`` = ΣF_fric / ΣF over those rows.
    NaN for a run written before the friction columns (2026-12-24) or that never got that deep."""
    from spgfem.output import read_history

    out_dir = Path(out_dir)
    h = read_history(out_dir / "energies.csv")
    z0 = json.loads((out_dir / "summary.json").read_text())["inputs"]["blade_start_edge_z"]
    keys = ("mean_force_N", "mean_friction_force_N", "mean_normal_force_N", "mean_normal_force_sum_N", "friction_share")
    if "blade.friction_force_z" not in h:
        return dict.fromkeys(keys, math.nan)
    sel = (-h["blade.disp_z"] - z0 >= min_depth) & np.isfinite(h["blade.friction_force_z"])
    if not sel.any():
        return dict.fromkeys(keys, math.nan)
    f, f_fric, n_sum = h["blade.force_z"][sel], h["blade.friction_force_z"][sel], h["blade.normal_force_sum"][sel]
    return dict(zip(keys, (float(f.mean()), float(f_fric.mean()), float((f - f_fric).mean()), float(n_sum.mean()),
                           float(f_fric.sum() / f.sum()))))


def plot(rec: ShearRecord, path: Path, title: str = "", site: str = "soil-only", edge_z0: float | None = None,
         tau_min_depth: float = 10.0 * MM) -> Path:
    """The figure of one run (``force_displacement.png``): :func:`plot_cases` with the paper's value
    that applies to the site — the measured maximum for soil only, the peak-depth band otherwise."""
    soil = site == "soil-only"
    return plot_cases({f"spgfem, site {site}": rec}, path, title,
                      edge_z0=None if edge_z0 is None else {f"spgfem, site {site}": edge_z0},
                      tau_min_depth=tau_min_depth, show_soil_max=soil, show_peak_depth=not soil)


def plot_cases(records: dict, path: Path, title: str = "in-situ shear", edge_z0: dict | None = None,
               tau_min_depth: float = 10.0 * MM, show_soil_max: bool = True, show_peak_depth: bool = True) -> Path:
    """Force and shear stress of several runs on one figure (e.g. soil only, site I, site II).

    ``records``: label → :class:`ShearRecord`. The force is drawn against the edge position below
    the ground, −z_edge = s − z₀ (mm; negative while the blade is still above the ground, e.g. cutting
    the stem at site I; s the displacement), with the start height z₀ from ``edge_z0`` (label → m, the
    summary's ``blade_start_edge_z``) or recovered from the record's last row, z₀ = s − d.
    The paper's published values (:data:`PAPER`) are marked: the measured soil-only maximum and the
    peak shear-stress depth band with its simulated peak. The shear stress is drawn where the cut is
    at least ``tau_min_depth`` deep (the range its peak is taken over: τ = F/(w·d) divides by d → 0 in
    the first millimetres)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for label, rec in records.items():
        a = rec.arrays()
        if a["depth"].size == 0:
            continue
        if edge_z0 and label in edge_z0:
            z0 = float(edge_z0[label])
        else:
            z0 = a["displacement"][-1] - a["depth"][-1] if a["depth"][-1] > 0 else None
        line = None
        if z0 is not None:   # unknown start height (no edge_z0, never below the ground): no force curve
            x = (a["displacement"] - z0) * 1e3
            line, = ax[0].plot(x, a["force"], "-", label=label)
            if len(records) == 1:   # one run: its force split by the part the blade presses on
                for part, style in (("soil", ":"), ("stem", "--"), ("roots", "-.")):
                    f = a[f"force_{part}"]
                    if np.isfinite(f).all() and np.abs(f).max(initial=0.0) > 0.0:
                        ax[0].plot(x, f, style, lw=1, label=f"on {part}")
        sel = a["depth"] >= tau_min_depth
        if sel.any():
            ax[1].plot(a["shear_stress"][sel] / 1e3, a["depth"][sel] * 1e3, "-", label=label,
                       color=None if line is None else line.get_color())
    if show_soil_max:
        f = PAPER["soil_only_max_force_measured_N"]
        ax[0].axhline(f, color="k", ls="--", lw=1, label=f"measured max, soil only ({f:g} N)")
    ax[0].axvline(0.0, color="0.6", lw=0.8)
    ax[0].set_xlabel("blade edge below the ground (mm)")
    ax[0].set_ylabel("vertical blade force (N)")
    ax[0].legend(fontsize=8)
    if show_peak_depth:
        lo, hi = PAPER["peak_shear_stress_depth_range_mm"]
        sim = PAPER["peak_shear_stress_depth_simulated_mm"]
        ax[1].axhspan(lo, hi, color="0.88", label=f"paper: peak at {lo:g}–{hi:g} mm")
        ax[1].axhline(sim, color="k", ls="--", lw=1, label=f"paper's simulation: {sim:g} mm")
    ax[1].set_xlabel(f"shear stress F/(w·d) (kPa), d ≥ {tau_min_depth * 1e3:g} mm")
    ax[1].set_ylabel("cut depth (mm)")
    ax[1].set_ylim(155.0, 0.0)
    if ax[1].get_legend_handles_labels()[0]:
        ax[1].legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


# ---------------------------------------------------------------------------------------------
def run(cfg: ShearConfig, out_dir: Path | str | None, resume: Path | str | None = None, progress: bool = True,
        sm: ShearModel | None = None) -> dict:
    """Run (or resume) an in-situ shear test; returns the summary (also ``summary.json``).

    Outputs in ``out_dir``: force_displacement.csv/.png, energies.csv (the integrator history),
    summary.json, fields_*.vtu + fields.pvd, checkpoint.npz (periodic; also on Ctrl-C), on a failure
    checkpoint_last_good.npz (the state before the failing step).

    ``resume``: the directory of an earlier run of the same case (``config.json`` names it), which
    continues from its checkpoint. A ``cfg.stroke`` longer than that run's, and nothing else changed,
    extends it (``inputs.stroke_extended_from`` in the summary lists the strokes it was extended from;
    the checkpoints keep them): the same solution as one long run,
    but not the same bytes, since the shorter run's last step landed on its end with a shortened Δt.
    """
    from . import checkpoint
    from .integrator import Simulation, new_state, next_scheduled_time
    from .output import RunOutput

    cfg.validate()
    if out_dir is None and resume is None:
        raise UserError("shear: give an output directory (or a directory to resume)")
    out_dir = Path(out_dir) if out_dir is not None else None
    resume_dir = Path(resume) if resume is not None else None
    fp_resume = None       # the fingerprint of the checkpoint to resume, when it is not this run's
    stroke_from = None     # the stroke of the run being extended (m), when the stroke changes
    if resume_dir is not None:
        ck = resume_dir / "checkpoint.npz"
        if not ck.is_file():
            raise UserError(f"shear: --resume {str(resume_dir)!r} has no checkpoint.npz")
        prev_cfg = resume_dir / "config.json"
        if prev_cfg.is_file():
            old = json.loads(prev_cfg.read_text())
            new = cfg.fingerprint_inputs()
            fp_old = checkpoint.fingerprint(old)
            if fp_old != checkpoint.fingerprint(new):
                diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                if diff != ["stroke"]:
                    hint = ""
                    if "speed" in diff and isinstance(old.get("speed"), (int, float)) and cfg.speed_is_default:
                        # the run was made at another speed, e.g. a former default of the case (0.5 m/s
                        # for every case before 2026-12-25; 0.25 m/s for site I's coarse mesh until late
                        # that day)
                        hint = (f"; this run used {old['speed']:g} m/s and the case's default speed is now "
                                f"{cfg.speed:g} m/s: give --speed {old['speed']:g} to continue this run")
                    raise UserError(f"shear: resume directory {str(resume_dir)!r} is from another case (differs in "
                                    + ", ".join(f"{k}: {old.get(k)!r} there, {new.get(k)!r} here" for k in diff)
                                    + ")" + hint)
                # only the stroke differs: the run goes on to the new, longer end (a finished shorter
                # stroke is extended); its checkpoint carries the old case's fingerprint, or the new
                # one's if an extension died between re-saving it and rewriting config.json
                old_stroke = float(old["stroke"])
                if cfg.stroke < old_stroke:
                    raise UserError(f"shear: stroke = {cfg.stroke * 1e3:g} mm is outside the allowed range "
                                    f"[{old_stroke * 1e3:g}, 200] mm for --resume {str(resume_dir)!r}: a resume "
                                    f"can extend the stroke of its run ({old_stroke * 1e3:g} mm), not shorten it")
                fp_resume = fp_old
                stroke_from = old_stroke
        out_dir = resume_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    if fp_resume is None:
        _write_config(out_dir, cfg)

    sm = sm or build(cfg)
    model = sm.model
    state = new_state(model.X)
    ms = sm.mass_scaling
    sim = Simulation(state, sm.providers, sm.constraints, damping=cfg.damping, **ms.simulation_kwargs())
    fp = checkpoint.fingerprint(cfg.fingerprint_inputs())
    width = 0.1
    blade = sm.blade
    stroke_time = (sm.edge_z0 + cfg.stroke) / cfg.speed
    rec = ShearRecord()
    ck_extra = {}          # kept in every checkpoint: the strokes a run was extended from
    hist_name = "energies.csv"
    interval = cfg.output_every / cfg.speed
    energy_interval = cfg.energy_every / cfg.speed
    keep_until = None
    history_until = None
    if resume_dir is not None:
        ck_extra.update(checkpoint.load(sim, out_dir / "checkpoint.npz", fp if fp_resume is None else (fp_resume, fp)))
        if fp_resume is not None:  # the directory becomes the extended case's: checkpoint first, then config
            strokes = ck_extra.get("stroke_extended_from", [])
            if not strokes or strokes[-1] != stroke_from:  # not again after an extension that died here
                ck_extra["stroke_extended_from"] = strokes + [stroke_from]
            checkpoint.save(sim, out_dir / "checkpoint.npz", fp, ck_extra)
            _write_config(out_dir, cfg)
        # keep the outputs on the schedule k·interval up to the checkpoint; the off-schedule row an
        # interrupted run wrote at its last step is dropped (the resumed run writes identical rows)
        if (out_dir / "force_displacement.csv").is_file():
            rec = ShearRecord.read_csv(out_dir / "force_displacement.csv")
            keep_until = _scheduled_until(rec.time, state.t, interval)
            if state.t >= stroke_time * (1 - 1e-12):  # a finished run: its last row stays (no step follows)
                keep_until = state.t * (1 + 1e-12)
            keep = [i for i, t in enumerate(rec.time) if t <= keep_until]
            rec = ShearRecord(*[[getattr(rec, f.name)[i] for i in keep] for f in dataclasses.fields(ShearRecord)])
        else:
            keep_until = state.t
        history_until = _history_until(out_dir / hist_name, state.t, energy_interval, stroke_time)
    inputs = {"config": cfg.echo(), "blade_start_edge_z": sm.edge_z0}
    if ck_extra.get("stroke_extended_from"):
        inputs["stroke_extended_from"] = ck_extra["stroke_extended_from"]
    out = RunOutput(out_dir, model, sm.providers, inputs=inputs,
                    vtu=cfg.vtu, history_name=hist_name, resume_until=keep_until, history_until=history_until)

    next_sample = [next_scheduled_time(state.t, interval)]

    def measure(s):
        t = s.state.t
        disp = cfg.speed * t
        depth = cut_depth(sm.edge_z0, disp)
        # the interval mean restarts only at scheduled samples: the extra sample of an interrupted
        # run leaves the average running, so that a resumed run continues it (identical results)
        on_schedule = t >= next_sample[0] * (1 - 1e-12)
        parts = {k: float(v[2]) for k, v in blade.mean_part_reaction(reset=on_schedule).items()}
        fz = float(blade.mean_reaction(reset=on_schedule)[2])
        if on_schedule:
            next_sample[0] = next_scheduled_time(t, interval)
        rec.add(t, disp, fz, depth, width, parts)

    next_ck = [state.t + cfg.checkpoint_every / cfg.speed]

    def sample(s):
        """The force record's sample and the VTU frame (the energies have their own schedule)."""
        measure(s)
        out.write_fields(s)
        rec.write_csv(out_dir / "force_displacement.csv")

    def on_output(s):
        # every energy_every of travel a row of energies.csv; every output_every the force sample
        # too (the first energy row at or after k·interval: the step the force schedule would take)
        out.write_history(s)
        if s.state.t >= next_sample[0] * (1 - 1e-12) or s.state.step == 0:
            sample(s)
            if s.state.t >= next_ck[0]:
                checkpoint.save(s, out_dir / "checkpoint.npz", fp, ck_extra)
                next_ck[0] = s.state.t + cfg.checkpoint_every / cfg.speed

    def last_sample(s):
        """The end of the run (or of its part, Ctrl-C): the energies row and the force sample of the
        last step, where the schedules did not write them (a Ctrl-C before a resumed run's first
        step needs neither: both files end at its checkpoint)."""
        if out.history.last_time is None or out.history.last_time < s.state.t:
            out.write_history(s)
        if not rec.time or rec.time[-1] < s.state.t:
            sample(s)

    def on_failure(s):
        checkpoint.save(s, out_dir / "checkpoint_last_good.npz", fp, ck_extra)
        rec.write_csv(out_dir / "force_displacement.csv")
        return str(out_dir / "checkpoint_last_good.npz")

    sim.on_failure = on_failure
    bar = None
    n_total = int(math.ceil(stroke_time / sim.dt))
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_total, initial=state.step, unit="step", desc=f"shear {cfg.site}", mininterval=1.0,
                   dynamic_ncols=True)

    def tick(s):
        if bar is not None:
            bar.update(1)
            if s.state.step % 50 == 0:
                depth = cut_depth(sm.edge_z0, cfg.speed * s.state.t)
                bar.set_postfix_str(f"depth {depth * 1e3:5.1f} mm  F {blade.reaction[2]:7.1f} N")

    status = "completed"
    t_wall = time.perf_counter()
    try:
        sim.run(end_time=stroke_time, n_steps=cfg.max_steps, callback=on_output,
                callback_interval=energy_interval, progress=tick)
        last_sample(sim)
        if cfg.max_steps is not None and state.t < stroke_time * (1 - 1e-9):
            status = "stopped (max_steps)"
    except KeyboardInterrupt:
        status = "interrupted"
        last_sample(sim)
        checkpoint.save(sim, out_dir / "checkpoint.npz", fp, ck_extra)
        _finish(cfg, sm, sim, rec, out, out_dir, status, time.perf_counter() - t_wall)
        raise
    finally:
        if bar is not None:
            bar.close()
    checkpoint.save(sim, out_dir / "checkpoint.npz", fp, ck_extra)
    return _finish(cfg, sm, sim, rec, out, out_dir, status, time.perf_counter() - t_wall)


def _write_config(out_dir: Path, cfg: ShearConfig) -> None:
    """``config.json``: the inputs a resume must match, written atomically (a crash leaves the old one)."""
    tmp = out_dir / "config.json.tmp"
    tmp.write_text(json.dumps(cfg.fingerprint_inputs(), indent=2, default=str))
    os.replace(tmp, out_dir / "config.json")


def _history_until(path: Path, t_ck: float, interval: float, stroke_time: float) -> float:
    """Latest ``energies.csv`` row to keep when resuming from a checkpoint at ``t_ck``: its rows on
    the energy schedule (:func:`_scheduled_until`); all of a finished run's."""
    if not path.is_file():
        return t_ck
    from .output import read_history

    times = read_history(path).get("time", np.array([]))
    if t_ck >= stroke_time * (1 - 1e-12):
        return t_ck * (1 + 1e-12)
    return _scheduled_until(times, t_ck, interval)


def _scheduled_until(times, t_ck: float, interval: float) -> float:
    """Latest output time to keep when resuming from a checkpoint at ``t_ck``.

    Outputs fall on the first step at or after k·interval; a run stopped early also wrote one
    off-schedule row at its last step (= ``t_ck``). That row is dropped when an earlier row already
    holds its slot k = ⌊t/interval⌋, so that the resumed run writes exactly the rows of an
    uninterrupted one.
    """
    times = [float(t) for t in times if t <= t_ck * (1 + 1e-12)]
    if not times:
        return -math.inf
    last = times[-1]
    if len(times) >= 2 and abs(last - t_ck) <= 1e-12 * max(t_ck, 1e-300):
        slot = lambda t: math.floor(t / interval * (1 + 1e-12))  # noqa: E731
        if slot(last) == slot(times[-2]):
            return times[-2] * (1 + 1e-12)
    return last * (1 + 1e-12)


def _finish(cfg, sm, sim, rec, out, out_dir, status, wall):
    from .output import read_history
    from .quasistatic import energy_ratio_check, kinetic_energy_split, loading_rate_scaling

    rec.write_csv(out_dir / "force_displacement.csv")
    res = analyse(rec, cfg.tau_min_depth)
    plot(rec, out_dir / "force_displacement.png", title=f"in-situ shear, site {cfg.site}, {cfg.mesh_label}",
         site=cfg.site, edge_z0=sm.edge_z0, tau_min_depth=cfg.tau_min_depth)
    hist = read_history(out_dir / "energies.csv") if (out_dir / "energies.csv").is_file() else {}
    qs = {}
    qs_bound = {}
    qs_phys = {}
    split = {}
    qs_note = None
    if hist and len(hist.get("kinetic_energy", [])) > 2:
        qs = energy_ratio_check(hist["kinetic_energy"], hist["internal_energy"])
        if "kinetic_energy_detached" in hist:  # informative: the verdict keeps the total kinetic energy
            qs_bound = energy_ratio_check(hist["kinetic_energy"] - hist["kinetic_energy_detached"],
                                          hist["internal_energy"])
        gaps = np.diff(hist["time"]) * cfg.speed if "time" in hist else np.array([])
        step_travel = cfg.speed * float(np.max(hist["dt"])) if "dt" in hist else 0.0
        if gaps.size and gaps.max() > 1.5 * cfg.energy_every + step_travel:   # part written before energy_every
            qs_note = (f"energies.csv has rows up to {gaps.max() * 1e3:.3g} mm of travel apart (part of the run "
                       f"was written before energy_every = {cfg.energy_every * 1e3:g} mm): the KE/IE maximum "
                       "may lie between those samples")
        if "kinetic_energy_physical" in hist:  # informative too (runs resumed from before 2026-12-24 lack it)
            qs_phys = energy_ratio_check(hist["kinetic_energy_physical"], hist["internal_energy"])
            if "index_of_max" in qs:
                split = kinetic_energy_split(hist, qs["index_of_max"])
        for q in (qs, qs_bound, qs_phys):   # where the maximum lies, as the user reads the force: travel and cut depth
            if "index_of_max" in q and "time" in hist:
                q["travel_at_max_m"] = cfg.speed * float(hist["time"][q["index_of_max"]])
                q["cut_depth_at_max_m"] = cut_depth(sm.edge_z0, q["travel_at_max_m"])
    counts = {"particles": int(sum(p.node_ids.size for p in sm.model.parts.values() if p.kind == "spg")),
              "elements": int(sum(p.n_cells for p in sm.model.parts.values() if p.kind == "fem")),
              "nodes": sm.model.n_nodes}
    broken, eroded = 0.0, 0
    for p in sm.providers:
        h = p.history()
        for k, v in h.items():
            if "broken" in k and "fraction" in k:
                broken = max(broken, float(v))
            if "eroded" in k:
                eroded += int(v)
    extra = {
        "results": res,
        "quasi_static": {"energy_ratio": qs, "verdict": bool(qs.get("passed", False)),
                         "energy_ratio_without_detached": qs_bound,
                         "detached_note": ("the kinetic energy without the free SPG particles and the nodes "
                                           "of eroded elements (debris); informative, not the verdict"),
                         **({"sampling_note": qs_note} if qs_note else {}),
                         "energy_ratio_physical_mass": qs_phys,
                         "kinetic_energy_split_at_max": split,
                         "physical_mass_note": ("energy_ratio_physical_mass: KE with the physical masses only, "
                                                "kinetic_energy_split_at_max: the KE of the verdict's maximum "
                                                "split into physical, lumped added and selective mass, "
                                                "and by part (by_part_J: the nodes each part holds alone, "
                                                "shared_nodes those of two parts such as soil-root co-nodes, "
                                                "and the selective share; spgfem.quasistatic.kinetic_energy_split); informative, "
                                                "not the verdict: the added mass is the simulated inertia"),
                         "criterion": "max E_kin/E_int ≤ 0.05 over the loading phase (spgfem.quasistatic)",
                         "loading_rate": loading_rate_scaling(REAL_SPEED, cfg.speed)},
        "mass_scaling": sm.mass_scaling.summary(),
        "broken_bond_fraction_max": broken,
        "eroded_elements": eroded,
        "counts": counts,
        "build": sm.info,
        "steps_this_run": sim.steps_done,   # steps and integrator_wall_time_s count every run of a resume
        "steps_per_second": sim.steps_done / wall if wall > 0 else math.nan,
        "particle_steps_per_second": counts["particles"] * sim.steps_done / wall if wall > 0 else math.nan,
        "run_wall_time_s": wall,
        "peak_rss_bytes": _peak_rss(),
    }
    if cfg.site == "soil-only":
        extra["reference"] = {"max_force_measured_N": PAPER["soil_only_max_force_measured_N"],
                              "max_force_lsdyna_N": PAPER["soil_only_max_force_lsdyna_N"]}
    path = out.finish(sim, status=status, extra=extra)
    return json.loads(path.read_text())


def _peak_rss() -> int:
    import resource

    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024
