"""The subcommands; each module has ``register(subparsers, common_parent)``, in help order."""

from . import data, evaluate, features, predict, retarget, score, skin, train, tune, view

REGISTRY: list = [predict.register, view.register, skin.register, retarget.register, features.register, score.register,
                  evaluate.register, tune.register, data.register, train.register]
