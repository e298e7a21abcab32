"""Subcommands beyond ``features``; each module has ``register(subparsers, common_parent)``."""

from . import data, predict, score, train

REGISTRY: list = [predict.register, score.register, data.register, train.register]
