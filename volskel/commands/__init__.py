"""Subcommands beyond ``features``; each module has ``register(subparsers, common_parent)``."""

REGISTRY: list = []
