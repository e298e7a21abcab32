"""numpy.f2py and numpy.testing stay unloaded through scipy's import, and work when used."""

import subprocess
import sys

import pytest

LOADED = "print([m for m in ('numpy.f2py.f2py2e', 'numpy.testing._private.utils') if m in sys.modules])"


def _run(code: str) -> list[str]:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip().splitlines()


def test_scipy_import_loads_the_deferred_submodules_without_volskel():
    """The premise: scipy's array-API shim imports both. A scipy that does not (older ones, or a
    fixed one) needs no deferring: then volskel/lazy_numpy.py can go."""
    out = _run(f"import sys, scipy.sparse, scipy.spatial, scipy.ndimage\n{LOADED}")
    if out[-1] == "[]":
        pytest.skip("this scipy imports neither numpy.f2py nor numpy.testing")
    assert out[-1] == "['numpy.f2py.f2py2e', 'numpy.testing._private.utils']", out


def test_after_import_volskel_scipy_leaves_them_unloaded_until_used():
    out = _run("import sys, volskel\n"
               "import scipy.sparse, scipy.sparse.csgraph, scipy.spatial, scipy.ndimage\n"
               f"{LOADED}\n"
               "import numpy as np\n"
               "from numpy.testing import assert_allclose\n"
               "assert_allclose(np.ones(3), 1.0)\n"
               "print(np.f2py.__name__, sys.modules['numpy.testing'] is np.testing)\n"
               f"{LOADED}\n")
    assert out[0] == "[]", out
    assert out[1] == "numpy.f2py True", out
    assert out[2] == "['numpy.f2py.f2py2e', 'numpy.testing._private.utils']", out  # loaded on first use


def test_install_is_idempotent_and_leaves_an_imported_scipy_alone():
    out = _run("import sys, volskel, volskel.lazy_numpy as L\n"
               "L.install(); L.install()\n"
               "print(sum(isinstance(f, L._BeforeScipy) for f in sys.meta_path))\n"
               "import scipy.sparse\n"
               "print(sum(isinstance(f, L._BeforeScipy) for f in sys.meta_path))\n"
               "L.install()\n"
               "print(sum(isinstance(f, L._BeforeScipy) for f in sys.meta_path), L.defer_submodules())\n")
    assert out == ["1", "0", "0 []"], out
