"""Sub-commands of ``ctbc``; each module has ``register(subparsers)``."""
