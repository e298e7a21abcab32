"""numpy's f2py and testing load on first use, not when scipy is imported.

scipy's vendored array-API shim (``scipy/_lib/array_api_compat/numpy``, imported by every scipy
subpackage volskel uses) copies numpy's namespace with ``from numpy import *`` and a ``hasattr``
over ``dir(numpy)``. That asks numpy's lazy ``__getattr__`` for each of its submodules, so it
imports numpy.f2py (Fortran wrapping) and numpy.testing: 0.06-0.09 s of a one-mesh ``volskel
predict`` (``python -X importtime``; numpy 2.4, scipy 1.17), for modules nothing there calls.
Here the two become :class:`importlib.util.LazyLoader` modules just before scipy is first
imported: the shim gets module objects, and a module runs its code only when one of its
attributes is first read (``from numpy.testing import assert_allclose``), so nothing that uses
them sees a difference. (numpy.ma, which the shim imports too, is left alone: ``np.unique``
calls ``np.ma.is_masked``, so every prediction loads it anyway.)

:func:`install` (``import volskel`` calls it) adds a finder to ``sys.meta_path`` that does this
when anything first imports scipy, and then removes itself; it imports nothing before that, so
``volskel --help`` still imports neither numpy nor scipy.
"""

from __future__ import annotations

import importlib.util
import sys

#: The numpy submodules scipy's import touches and a prediction does not use.
DEFERRED = ("numpy.f2py", "numpy.testing")


def defer_submodules(names: tuple[str, ...] = DEFERRED) -> list[str]:
    """Put a lazily executed module in ``sys.modules`` (and on numpy) for each of ``names`` not
    imported yet; returns the names deferred. Imports numpy itself."""
    import numpy

    deferred = []
    for name in names:
        if name in sys.modules:
            continue
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)  # lazy: sets it up to run on first attribute access
        # as the import system does for a loaded submodule (numpy's __getattr__ then never runs)
        setattr(numpy, name.rsplit(".", 1)[1], module)
        deferred.append(name)
    return deferred


class _BeforeScipy:
    """A ``sys.meta_path`` finder that finds nothing: on the first import of scipy it defers
    numpy's submodules and leaves the path, and the import goes on as usual."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy":
            try:
                sys.meta_path.remove(self)
            except ValueError:  # another thread got here first
                return None
            defer_submodules()
        return None


def install() -> None:
    """Defer numpy's unused submodules at the first import of scipy (nothing if scipy is in already)."""
    if "scipy" not in sys.modules and not any(isinstance(f, _BeforeScipy) for f in sys.meta_path):
        sys.meta_path.insert(0, _BeforeScipy())
