"""User-facing errors: the CLI prints their message on one line and exits with their code."""


class VolskelError(Exception):
    """An error caused by the user's input or environment, not a bug.

    The command line prints ``str(error)`` on one line of stderr and exits with ``exit_code``.
    """

    exit_code = 2


class InputError(VolskelError):
    """Bad input file or argument (missing, unreadable, degenerate, unsupported)."""


class MissingDependencyError(VolskelError):
    """An optional library (assimp, torch, ...) is needed but not installed."""


class NoSkinError(InputError):
    """A mesh file read as a rig has no skin (no bones): a caller may rig it instead."""
