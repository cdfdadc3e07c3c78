"""``spgfem shear``: the in-situ blade shear test of the primary paper (the main job)."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "shear", help="in-situ blade shear of the maize root-soil composite (main job)",
        description="Run the primary paper's in-situ shear test: a rigid blade cuts the SPG soil / FEM "
                    "stubble composite at site I (stem centre), site II (40 mm off) or soil only. Writes "
                    "force_displacement.csv/.png, energies.csv, summary.json, a VTU/PVD series and "
                    "checkpoints into --out.")
    p.add_argument("--site", default="II", choices=["I", "II", "soil-only"], help="cutting position (default II)")
    p.add_argument("--offset-mm", type=float, default=None,
                   help="cutting plane distance from the stem axis in mm (overrides the site's offset)")
    p.add_argument("--resolution", default="default", choices=["tiny", "coarse", "default", "fine"],
                   help="mesh resolution preset (default: default; tiny is for tests)")
    p.add_argument("--speed", type=float, default=None,
                   help="simulated blade speed, m/s (default: the case's measured quasi-static speed, 0.5 for soil only "
                        "(default, fine) and site II (default), 0.125 for site I (coarse), 0.25 for site I and the other meshes)")
    p.add_argument("--stroke-mm", type=float, default=150.0, help="final cut depth, mm (default 150)")
    p.add_argument("--outer-soil", default="rigid", choices=["rigid", "particles", "none"],
                   help="outer soil across the 2 mm gap: rigid confining wall (default), SPG particles, none")
    p.add_argument("--bond-fs", type=float, default=None, help="SPG bond failure FS (effective plastic strain)")
    p.add_argument("--bond-fs-length", default=None, metavar="MM|paper",
                   help="length-scaled bond failure: FS holds at this particle spacing (mm) and scales as "
                        "FS*L/h elsewhere (ours, not LS-DYNA's); 'paper' = the paper's inner-soil spacing, "
                        "3.859 mm; default: FS unscaled")
    p.add_argument("--volume-fail", type=float, default=None,
                   help="SPG particles compressed to this fraction of their initial volume become free "
                        "(default 0.1; 0 = off)")
    p.add_argument("--sfs", type=float, default=None, help="blade penalty scale SFS (LS-DYNA; default 10)")
    p.add_argument("--vdc", type=float, default=None,
                   help="viscous damping of the blade contact, %% of critical (LS-DYNA VDC; default 0)")
    p.add_argument("--stiffness-damping", type=float, default=None, metavar="COEF",
                   help="Rayleigh stiffness damping of the stem and roots, fraction of critical at the "
                        "highest element frequency 2/dt* (after LS-DYNA *DAMPING_PART_STIFFNESS; default 0, "
                        "at most 0.25); the stubble is mass-scaled to keep its damped step")
    p.add_argument("--sst-factor", type=float, default=None,
                   help="contact thickness of the soil particles against the blade, SST = factor * V^(1/3) "
                        "(0 = point contact)")
    p.add_argument("--sst-mm", type=float, default=None,
                   help="contact thickness of the soil particles against the blade as one length for all, mm "
                        "(LS-DYNA SST; overrides --sst-factor)")
    p.add_argument("--imscl", type=int, default=None, choices=(0, 1),
                   help="mass scaling of the FEM stubble: 1 selective (LS-DYNA IMSCL; its translational mass stays "
                        "physical; default), 0 conventional")
    p.add_argument("--stem-fs", type=float, default=None,
                   help="effective plastic strain at which a stem element erodes (*MAT_003 FS; 0 = never; "
                        "default 0.1, our choice: the paper gives none)")
    p.add_argument("--cut-band-mm", type=float, default=None,
                   help="soil mesh size (mm) in a ±10 mm band around the cutting plane (default: none); "
                        "with --bond-fs-length paper, 6 at the default resolution removes the default "
                        "mesh's rate dependence, and 4 at the fine one keeps the refinement (docs/shear.md)")
    p.add_argument("--soil-size-mm", type=float, default=None,
                   help="inner-soil mesh size (= particle spacing), mm, in place of the resolution preset's "
                        "(12 / 8 / 5 mm at coarse / default / fine); [2, 20]")
    p.add_argument("--visibility", action="store_true",
                   help="visibility criterion for the blade: SPG neighbours on its two faces do not interact "
                        "through it (our option, not LS-DYNA's; default off)")
    p.add_argument("--soil", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a field of the inner-soil card (fhwa_soil, SI units), e.g. --soil COH=1.2e5 "
                        "--soil PHIMAX=0.5; repeatable")
    p.add_argument("--out", type=Path, default=None, help="output directory (default results/shear/SITE_RESOLUTION)")
    p.add_argument("--resume", type=Path, default=None, help="continue the run in this directory from its checkpoint (give the same options; a larger --stroke-mm extends a finished run)")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps (partial run)")
    p.add_argument("--no-vtu", action="store_true", help="do not write the VTU/PVD series")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def config_from_args(args):
    from spgfem.errors import UserError
    from spgfem.shear import ShearConfig

    kw = dict(site=args.site, resolution=args.resolution, speed=args.speed, stroke=args.stroke_mm * 1e-3,
              outer_soil=args.outer_soil, vtu=not args.no_vtu, max_steps=args.max_steps)
    if args.offset_mm is not None:
        kw["offset"] = args.offset_mm * 1e-3
    if args.bond_fs is not None:
        kw["bond_fs"] = args.bond_fs
    if args.bond_fs_length is not None:
        kw["bond_fs_length"] = _bond_fs_length(args.bond_fs_length)
    if args.volume_fail is not None:
        kw["volume_fail"] = args.volume_fail
    if args.sfs is not None:
        kw["contact_sfs"] = args.sfs
    if args.vdc is not None:
        kw["contact_vdc"] = args.vdc
    if args.stiffness_damping is not None:
        kw["stiffness_damping"] = args.stiffness_damping
    if args.sst_factor is not None:
        kw["contact_sst_factor"] = args.sst_factor
    if args.sst_mm is not None:
        kw["contact_sst"] = args.sst_mm * 1e-3
    if args.imscl is not None:
        kw["imscl"] = args.imscl
    if args.stem_fs is not None:
        kw["stem_erosion_strain"] = args.stem_fs
    if args.cut_band_mm is not None:
        kw["cut_band_size"] = args.cut_band_mm / 1000.0   # as --soil-size-mm: 9 * 1e-3 != 9e-3
    if args.soil_size_mm is not None:
        kw["soil_size"] = args.soil_size_mm / 1000.0   # not * 1e-3: 4.5 * 1e-3 != 4.5e-3 (resume compares)
    if args.visibility:
        kw["tool_visibility"] = True
    soil = {}
    for item in args.soil:
        field, sep, value = item.partition("=")
        if not sep or not field.strip():
            raise UserError(f"--soil {item!r}: expected FIELD=VALUE, e.g. COH=1.2e5")
        try:
            soil[field.strip()] = float(value)
        except ValueError:
            raise UserError(f"--soil {item!r}: {value!r} is not a number") from None
    if soil:
        kw["soil"] = soil
    return ShearConfig(**kw).validate()


def _bond_fs_length(text: str) -> float:
    """``--bond-fs-length``: 'paper' or a length in mm, returned in m."""
    from spgfem.errors import UserError
    from spgfem.shear import PAPER_PARTICLE_SPACING

    if text.strip().lower() == "paper":
        return PAPER_PARTICLE_SPACING
    try:
        return float(text) / 1000.0   # as --soil-size-mm: 3.9 / 1000 == 3.9e-3
    except ValueError:
        raise UserError(f"--bond-fs-length {text!r}: expected a length in mm, [0.5, 50], or 'paper'") from None


def _run(args) -> int:
    from spgfem.shear import run

    cfg = config_from_args(args)
    out = args.out or Path("results") / "shear" / default_out_name(cfg)
    s = run(cfg, out if args.resume is None else args.resume, resume=args.resume, progress=not args.no_progress)
    print("\n".join(report_lines(s, cfg, out if args.resume is None else args.resume)))
    return 0


def default_out_name(cfg) -> str:
    """``SITE_RESOLUTION``, with ``_vX`` when the blade speed is not the case's default (X m/s;
    :func:`spgfem.shear.default_speed`), ``_soilXmm`` when the soil mesh size is set in place of the preset's and
    ``_fsLpaper`` or ``_fsLXmm`` with a length-scaled bond failure (X to 6 digits: two lengths that
    share a directory would refuse each other's resume), ``_bandXmm`` with a refinement band
    along the cutting plane and ``_sdCOEF`` with stiffness damping of the stubble."""
    from spgfem.shear import PAPER_PARTICLE_SPACING

    name = f"{cfg.site}_{cfg.resolution}"
    if not cfg.speed_is_default:
        name += f"_v{cfg.speed:g}"
    if cfg.soil_size is not None:
        name += f"_soil{cfg.soil_size * 1e3:g}mm"
    if cfg.bond_fs_length is not None:
        name += "_fsLpaper" if cfg.bond_fs_length == PAPER_PARTICLE_SPACING else f"_fsL{cfg.bond_fs_length * 1e3:g}mm"
    if cfg.cut_band_size is not None:
        name += f"_band{cfg.cut_band_size * 1e3:g}mm"
    if cfg.stiffness_damping:
        name += f"_sd{cfg.stiffness_damping:g}"
    return name


def report_lines(s: dict, cfg, out) -> list[str]:
    """What ``spgfem shear`` prints of a finished run's summary ``s``; a run that is not quasi-static
    gets the advice to rerun it slower and compare (E3)."""
    r = s["results"]
    qs = s["quasi_static"]["energy_ratio"]
    default = " (the case's default)" if cfg.speed_is_default else ""
    lines = [f"{s['status']}: site {cfg.site} at {cfg.speed:g} m/s{default}, {s['counts']['particles']} particles, "
             f"{s['counts']['elements']} elements, {s['steps']} steps, {s['run_wall_time_s']:.0f} s"]
    below = r.get("max_force_below_ground_N", float("nan"))
    extra = f" (below the ground {below:.1f} N)" if below == below and below < r["max_force_N"] else ""
    lines.append(f"  max force {r['max_force_N']:.1f} N{extra}, mean force {r['mean_force_N']:.1f} N, peak shear "
                 f"stress {r['peak_shear_stress_Pa'] / 1e3:.1f} kPa at {r['peak_shear_stress_depth_m'] * 1e3:.0f} mm")
    where = ""
    if qs.get("cut_depth_at_max_m", 0.0) > 0.0:
        where = f" at {qs['cut_depth_at_max_m'] * 1e3:.0f} mm of cut"
    elif "travel_at_max_m" in qs:   # the edge still above the ground (site I: the stem above it)
        where = f" at {qs['travel_at_max_m'] * 1e3:.0f} mm of blade travel, the edge above the ground"
    lines.append(f"  quasi-static: KE/IE max {qs.get('ke_ie_max', float('nan')):.3f}{where} -> "
                 f"{'passed' if s['quasi_static']['verdict'] else 'NOT passed'}; energy balance error "
                 f"{s['energies']['balance_error']:.2e}; outputs in {out}")
    split = s["quasi_static"].get("kinetic_energy_split_at_max") or {}
    if "physical_fraction" in split:
        lines.append(f"  its kinetic energy {split['total_J']:.3g} J: {100 * split['physical_fraction']:.0f} % in "
                     f"the physical mass, {100 * split['added_lumped_fraction']:.0f} % in the lumped added mass, "
                     f"{100 * split['selective_fraction']:.0f} % in the selective mass (mass scaling)")
    frac = split.get("by_part_fraction") or {}
    if frac:
        label = {"selective": "element deformation modes (selective mass)"}
        shown = [(name, f) for name, f in list(frac.items())[:4] if f >= 0.005]
        if shown:
            lines.append("  where it moves: "
                         + ", ".join(f"{label.get(name, name.replace('_', ' '))} {100 * f:.0f} %" for name, f in shown)
                         + (" (shared nodes: those of two or more parts, e.g. soil and roots)"
                            if any(name == "shared_nodes" for name, _ in shown) else ""))
    if not s["quasi_static"]["verdict"] and qs:
        lines.append(f"  not quasi-static at {cfg.speed:g} m/s: rerun at --speed {0.5 * cfg.speed:g} (a slower "
                     f"blade lowers KE/IE) and compare the two runs' forces (two-speed check, "
                     f"examples/shear_speed_study.py)")
    return lines
