"""Subcommands beyond ``features``; each module has ``register(subparsers, common_parent)``."""

from . import data, score

REGISTRY: list = [score.register, data.register]
