"""Subcommands beyond ``features``; each module has ``register(subparsers, common_parent)``."""

from . import data, evaluate, predict, score, skin, train, tune, view

REGISTRY: list = [predict.register, view.register, skin.register, score.register, evaluate.register, tune.register,
                  data.register, train.register]
