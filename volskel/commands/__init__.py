"""Subcommands beyond ``features``; each module has ``register(subparsers, common_parent)``."""

from . import score

REGISTRY: list = [score.register]
