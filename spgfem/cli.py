"""The ``spgfem`` command line.

Subcommands live one per module in :mod:`spgfem.commands`; each module defines
``register(subparsers)`` which adds its parser and sets ``func(args) -> int``. Errors the user can
fix (:class:`spgfem.errors.UserError`, material card errors) exit with code 2 and one line; a
failed run with 1; an interrupted one (Ctrl-C, SIGTERM, SIGHUP) with 128 + the signal's number.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import signal
import sys


def build_parser() -> argparse.ArgumentParser:
    from . import __version__, commands

    parser = argparse.ArgumentParser(
        prog="spgfem",
        description="SPG soil + FEM solids: blade shear of root-soil composites, virtual lab, calibration.",
    )
    parser.add_argument("--version", action="version", version=f"spgfem {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        try:
            mod = importlib.import_module(f"spgfem.commands.{info.name}")
            mod.register(sub)
        except Exception as exc:  # a broken subcommand must not take the others down
            _register_broken(sub, info.name, exc)
    return parser


def _register_broken(sub, name: str, exc: Exception) -> None:
    from .errors import UserError

    reason = f"{type(exc).__name__}: {exc}"
    p = sub.add_parser(name.replace("_", "-"), help=f"(unavailable: {reason})", add_help=True)

    def fail(args):
        raise UserError(f"command {name!r} is unavailable: {reason}")

    p.set_defaults(func=fail)


def main(argv: list[str] | None = None) -> int:
    from .errors import SimulationError, UserError
    from .interrupts import install_immediate_handlers, interrupt_signal_of

    try:
        from materials.registry import MaterialCardError
    except Exception:  # pragma: no cover
        MaterialCardError = UserError  # type: ignore

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    install_immediate_handlers()   # SIGTERM / SIGHUP take the Ctrl-C path (partial outputs) too
    try:
        return int(args.func(args) or 0)
    except (UserError, MaterialCardError, FileNotFoundError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        _tell(f"spgfem {args.command}: error: {msg}")
        return 2
    except SimulationError as exc:
        _tell(f"spgfem {args.command}: run failed: {exc}")
        sig = interrupt_signal_of(exc)   # a signal that came while the failed run was saving its state
        return 1 if sig is None else 128 + sig
    except KeyboardInterrupt as exc:   # Ctrl-C, or SIGTERM / SIGHUP (spgfem.interrupts)
        sig = interrupt_signal_of(exc) or signal.SIGINT
        _tell(f"spgfem {args.command}: interrupted ({signal.Signals(sig).name})")
        return 128 + sig


def _tell(line: str) -> None:
    """One line on stderr; a terminal that hung up (SIGHUP) must not change the exit code."""
    try:
        print(line, file=sys.stderr)
    except OSError:
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
