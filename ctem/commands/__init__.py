"""One module per ``ctem`` subcommand; each defines ``register(subparsers)``."""
