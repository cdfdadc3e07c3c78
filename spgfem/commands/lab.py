"""``spgfem lab``: the virtual laboratory rigs (:mod:`spgfem.lab`).

``spgfem lab --list`` lists the rigs (a rig whose module is missing or fails to import is listed as
unavailable with the reason); ``spgfem lab RIG [rig options] [--out DIR] [--no-vtu] [--no-progress]``
runs one. The rig's own options come from its ``add_arguments(parser)``; its parser is built only
when that rig is asked for, so a broken rig never takes the CLI (or the other rigs) down.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "lab", help="virtual laboratory: direct shear, compression, root tension/shear, pull-out, composite box",
        description="Run a standard soil/root laboratory test as a ready rig. 'spgfem lab --list' lists the "
                    "rigs; 'spgfem lab RIG --help' shows a rig's options. Outputs (RIG.csv, RIG.png, "
                    "summary.json, VTU/PVD series) go to --out (default results/lab/RIG).",
        add_help=True)
    p.add_argument("--list", action="store_true", help="list the rigs and whether they are available")
    p.add_argument("rig", nargs="?", help="rig name (see --list)")
    p.add_argument("rig_args", nargs=argparse.REMAINDER, help="rig options (see spgfem lab RIG --help)")
    p.set_defaults(func=_run)


def rig_status() -> list[tuple[str, str, str | None]]:
    """[(name, title, None | reason unavailable)] for every rig in :data:`spgfem.lab.RIGS`."""
    from spgfem import lab

    rows = []
    for name in lab.RIGS:
        try:
            mod = lab.load(name)
            for attr in ("TITLE", "Config", "add_arguments", "config_from_args", "run"):
                if not hasattr(mod, attr):
                    raise AttributeError(f"module {lab.RIGS[name]} has no {attr}")
            rows.append((name, str(mod.TITLE), None))
        except Exception as exc:  # noqa: BLE001 - any failure makes the rig unavailable, never the CLI
            rows.append((name, "", f"{type(exc).__name__}: {exc}"))
    return rows


def rig_parser(name: str, mod) -> argparse.ArgumentParser:
    """The parser of one rig: its own options plus --out, --no-vtu, --no-progress."""
    p = argparse.ArgumentParser(prog=f"spgfem lab {name}", description=getattr(mod, "TITLE", name))
    mod.add_arguments(p)
    g = p.add_argument_group("output")
    g.add_argument("--out", type=Path, default=None, help=f"output directory (default results/lab/{name})")
    g.add_argument("--no-vtu", action="store_true", help="do not write the VTU/PVD series")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _run(args) -> int:
    from spgfem import lab
    from spgfem.errors import UserError

    if args.list or not args.rig:
        rows = rig_status()
        width = max(len(n) for n, _, _ in rows)
        for name, title, reason in rows:
            print(f"{name:<{width}}  {title if reason is None else '(unavailable: ' + reason + ')'}")
        return 0 if args.list else 2
    name = args.rig
    try:
        mod = lab.load(name)
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise UserError(f"rig {name!r} is unavailable: {type(exc).__name__}: {exc}") from None
    p = rig_parser(name, mod)
    rargs = p.parse_args(args.rig_args)
    cfg = mod.config_from_args(rargs)
    if rargs.no_vtu and hasattr(cfg, "vtu"):
        cfg.vtu = False
    if hasattr(cfg, "validate"):
        cfg = cfg.validate() or cfg
    out = rargs.out or Path("results") / "lab" / name
    summary = mod.run(cfg, out, progress=not rargs.no_progress)
    print(format_summary(name, summary, out))
    return 0 if str(summary.get("status", "completed")).startswith("completed") else 1


def format_summary(name: str, s: dict, out) -> str:
    """A few lines: status, counts, steps, wall time, the scalar results."""
    lines = []
    c = s.get("counts", {})
    cnt = ", ".join(f"{v} {k}" for k, v in c.items() if v) if c else ""
    wall = s.get("wall_time_s")
    lines.append(f"{s.get('status', 'completed')}: {name}" + (f", {cnt}" if cnt else "")
                 + (f", {s['steps']} steps" if "steps" in s else "")
                 + (f", {wall:.0f} s" if isinstance(wall, (int, float)) else ""))
    res = s.get("results", {})
    for k, v in res.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            lines.append(f"  {k} = {v:.6g}" if math.isfinite(v) else f"  {k} = {v}")
    lines.append(f"  outputs in {out}")
    return "\n".join(lines)
