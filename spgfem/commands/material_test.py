"""``spgfem material-test CARD PATH``: drive one material point along a laboratory path.

CARD is a library card name (``spgfem material-test --list``) or a TOML card file with a ``model``
field. PATH is ``triaxial``, ``unconfined``, ``constrained``, ``simple_shear``, ``uniaxial`` or a
CSV file of strain increments (6 columns xx, yy, zz, xy, yz, zx, tensor shear; header optional).
Writes ``<out>/<card>_<path>.csv`` (strain, stress, p, q, history, diagnostics per step) and with
``--plot`` a PNG with the stress–strain curve and the p–q stress path. Uses
:mod:`materials.point_driver`; sign conventions there (arguments compression positive).
"""
from __future__ import annotations

from pathlib import Path

PATHS = ("triaxial", "unconfined", "constrained", "simple_shear", "uniaxial")


def register(sub) -> None:
    p = sub.add_parser("material-test", help="material-point test of a card (triaxial, shear, ...): CSV + plot",
                       description="Drive one material point of CARD (library name or TOML file) along PATH "
                                   f"({', '.join(PATHS)} or a CSV of strain increments) and write a CSV "
                                   "and optionally a stress-strain / stress-path plot.")
    p.add_argument("card", nargs="?", help="library card name or TOML card file")
    p.add_argument("path", nargs="?", help=f"one of {', '.join(PATHS)} or a CSV file of strain increments")
    p.add_argument("--confinement", type=float, default=0.0, help="triaxial confinement in Pa (compression +)")
    p.add_argument("--strain", type=float, default=0.1,
                   help="final axial strain (compression + for triaxial/unconfined/constrained, tension + for "
                        "uniaxial) or engineering shear strain for simple_shear (default 0.1)")
    p.add_argument("--steps", type=int, default=200, help="number of steps (default 200)")
    p.add_argument("--dt", type=float, default=1.0, help="time step per increment in s (rate models)")
    p.add_argument("--out", type=Path, default=Path("results") / "material_test", help="output directory")
    p.add_argument("--plot", action="store_true", help="also write a PNG plot")
    p.add_argument("--list", action="store_true", help="list the library cards and exit")
    p.set_defaults(func=_run)


def _load_card(name: str) -> tuple[dict, str]:
    from materials import library

    f = Path(name)
    if f.suffix == ".toml":
        if not f.is_file():
            raise FileNotFoundError(f"card file {name} not found")
        return library.load(str(f)), f.stem
    return library.load(name), name


def _run(args) -> int:
    import numpy as np

    from materials import library, point_driver as pd
    from spgfem.errors import UserError

    if args.list:
        for n in library.names():
            print(f"{n:24s} {library.load(n)['model']}")
        return 0
    if not args.card or not args.path:
        raise UserError("material-test needs CARD and PATH (see spgfem material-test --help)")
    if args.steps < 1:
        raise UserError(f"--steps = {args.steps} must be ≥ 1")
    if not np.isfinite(args.strain) or args.strain == 0:
        raise UserError(f"--strain = {args.strain} must be finite and non-zero")
    if args.confinement < 0 or not np.isfinite(args.confinement):
        raise UserError(f"--confinement = {args.confinement} Pa must be ≥ 0")
    card, label = _load_card(args.card)
    kind = args.path
    if kind == "triaxial":
        res = pd.triaxial(card, args.confinement, args.strain, args.steps, dt=args.dt)
    elif kind == "unconfined":
        res = pd.unconfined(card, args.strain, args.steps, dt=args.dt)
    elif kind == "constrained":
        res = pd.constrained(card, args.strain, args.steps, dt=args.dt)
    elif kind == "simple_shear":
        res = pd.simple_shear(card, args.strain, args.steps, dt=args.dt)
    elif kind == "uniaxial":
        res = pd.uniaxial(card, np.linspace(0.0, args.strain, args.steps + 1)[1:], dt=args.dt)
    else:
        f = Path(kind)
        if not f.is_file():
            raise UserError(f"PATH {kind!r} is neither one of {', '.join(PATHS)} nor an existing CSV file")
        try:
            deps = np.loadtxt(f, delimiter=",", ndmin=2, comments="#")
        except ValueError:
            deps = np.loadtxt(f, delimiter=",", ndmin=2, comments="#", skiprows=1)
        if deps.shape[1] != 6:
            raise UserError(f"{f}: strain-increment CSV needs 6 columns (xx, yy, zz, xy, yz, zx), got {deps.shape[1]}")
        res = pd.strain_path(card, deps, dt=args.dt)
        kind = f.stem
    args.out.mkdir(parents=True, exist_ok=True)
    comp = ("xx", "yy", "zz", "xy", "yz", "zx")
    header = (["step"] + [f"strain_{c}" for c in comp] + [f"stress_{c}_Pa" for c in comp] + ["p_Pa", "q_Pa"]
              + list(res.history_names) + ["plastic", "iterations", "residual"])
    n = res.stress.shape[0]
    table = np.column_stack([np.arange(n), res.strain, res.stress, res.p, res.q, res.hist, res.diag])
    csv = args.out / f"{label}_{kind}.csv"
    np.savetxt(csv, table, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    print(f"{label} ({res.model}) {kind}: {n - 1} steps, peak q = {res.peak_q:.6g} Pa, "
          f"unconverged returns {res.kernel_unconverged}, driver unconverged steps {res.driver_unconverged} -> {csv}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
        if args.path == "simple_shear":
            a1.plot(2 * res.strain[:, 5], res.stress[:, 5] / 1e3)
            a1.set_xlabel("shear strain γ")
            a1.set_ylabel("shear stress σ_zx (kPa)")
        elif args.path == "uniaxial":
            a1.plot(res.strain[:, 2], res.stress[:, 2] / 1e3)
            a1.set_xlabel("axial strain ε_zz")
            a1.set_ylabel("axial stress σ_zz (kPa)")
        else:
            a1.plot(res.axial_strain, res.q / 1e3)
            a1.set_xlabel("axial strain (compression +)")
            a1.set_ylabel("deviator q (kPa)")
        a2.plot(res.p / 1e3, res.von_mises / 1e3)
        a2.set_xlabel("p (kPa)")
        a2.set_ylabel("von Mises stress (kPa)")
        a1.set_title(f"{label}: {kind}")
        a2.set_title("stress path")
        for a in (a1, a2):
            a.grid(alpha=0.3)
        fig.tight_layout()
        png = csv.with_suffix(".png")
        fig.savefig(png, dpi=110)
        plt.close(fig)
        print(f"plot -> {png}")
    return 0
