"""One module per ``spgfem`` subcommand; each defines ``register(subparsers)``."""
