"""The pipeline's layers import one way: prediction (model, skeleton, features, io, skin, motion, library) never
imports training, so the two packages cannot form a circle again."""

import ast
from pathlib import Path

import volskel

PACKAGE = Path(volskel.__file__).parent
PREDICTION_LAYERS = ("model", "skeleton", "features", "io", "skin", "motion", "library")


def imported_modules(path: Path) -> set[str]:
    """Absolute names of the volskel modules a file imports, at any depth (function bodies included)."""
    package = ".".join(("volskel",) + path.relative_to(PACKAGE).parent.parts)
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)  # `from .. import train`
    return {n for n in names if n == "volskel" or n.startswith("volskel.")}


def test_the_import_walker_sees_relative_and_nested_imports(tmp_path):
    probe = PACKAGE / "model" / "_probe_for_test.py"
    probe.write_text("def f():\n    from ..train.loop import Trainer\n    from .. import train\n")
    try:
        found = imported_modules(probe)
    finally:
        probe.unlink()
    assert {"volskel.train.loop", "volskel.train"} <= found


def test_prediction_never_imports_training():
    offenders = []
    for layer in PREDICTION_LAYERS:
        for path in sorted((PACKAGE / layer).rglob("*.py")):
            bad = sorted(m for m in imported_modules(path) if m == "volskel.train" or m.startswith("volskel.train."))
            offenders += [f"{path.relative_to(PACKAGE)} imports {m}" for m in bad]
    assert not offenders, offenders
