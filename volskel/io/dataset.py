"""Datasets in the RigNet layout: ``obj/<id>.obj`` + ``rig_info/<id>.txt``, with optional
``meta.json`` ({"models": {id: {...}}}) and a split file.

Splits are read from ``split.json`` ({"train": [ids], "val": [...], "test": [...]}) or, as in
RigNet's release, from ``<split>_final.txt`` (one id per line).
"""

from __future__ import annotations

import json
import os
from functools import cached_property
from pathlib import Path

from ..errors import InputError


class RigDataset:
    """A folder in the RigNet layout. ``ids(split)`` lists the models with both files."""

    def __init__(self, root: str | os.PathLike):
        from ..paths import resolve

        self.root = resolve(root)
        if not self.root.exists():
            raise InputError(f"no such dataset: {self.root} (build it with `volskel data ...`, see docs/datasets-and-training.md)")
        if not (self.root / "obj").is_dir() or not (self.root / "rig_info").is_dir():
            raise InputError(f"{self.root}: not a RigNet-layout dataset (needs obj/ and rig_info/)")

    def mesh_path(self, model_id: str) -> Path:
        return self.root / "obj" / f"{model_id}.obj"

    def rig_path(self, model_id: str) -> Path:
        return self.root / "rig_info" / f"{model_id}.txt"

    @cached_property
    def all_ids(self) -> list[str]:
        rigs = {p.stem for p in (self.root / "rig_info").glob("*.txt")}
        return sorted(p.stem for p in (self.root / "obj").glob("*.obj") if p.stem in rigs)

    def _json(self, name: str):
        p = self.root / name
        try:
            return json.loads(p.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"{p}: not valid JSON ({type(exc).__name__})") from None
        except OSError as exc:
            raise InputError(f"{p}: cannot read ({exc.strerror or exc})") from None

    @cached_property
    def meta(self) -> dict:
        """{id: {"category": ..., ...}} from meta.json's "models" (entries that are not objects are ignored)."""
        if not (self.root / "meta.json").is_file():
            return {}
        doc = self._json("meta.json")
        models = doc.get("models", {}) if isinstance(doc, dict) else None
        if not isinstance(models, dict):
            raise InputError(f"{self.root / 'meta.json'}: expected {{\"models\": {{id: {{...}}}}}}")
        return {str(k): v for k, v in models.items() if isinstance(v, dict)}

    @cached_property
    def splits(self) -> dict[str, list[str]]:
        p = self.root / "split.json"
        if p.is_file():
            doc = self._json("split.json")
            if not isinstance(doc, dict):
                raise InputError(f"{p}: expected {{\"train\": [ids], \"val\": [...], \"test\": [...]}}")
            return {k: [str(i) for i in v] for k, v in doc.items() if isinstance(v, list)}
        out = {}
        for f in self.root.glob("*_final.txt"):
            out[f.name[: -len("_final.txt")]] = [line.strip() for line in f.read_text(errors="replace").splitlines()
                                                if line.strip()]
        return out

    def ids(self, split: str | None = None) -> list[str]:
        if split in (None, "all"):
            return self.all_ids
        if split not in self.splits:
            raise InputError(f"{self.root}: no split '{split}' (have: {', '.join(sorted(self.splits)) or 'none'})")
        have = set(self.all_ids)
        return [i for i in self.splits[split] if i in have]

    def category(self, model_id: str) -> str:
        return str(self.meta.get(model_id, {}).get("category", "other"))

    def load(self, model_id: str):
        """(mesh as trimesh.Trimesh in file order, Skeleton with weights sized to the mesh)."""
        from .mesh import load_mesh
        from .rignet import read_rignet

        mesh = load_mesh(self.mesh_path(model_id))
        return mesh, read_rignet(self.rig_path(model_id), n_vertices=len(mesh.vertices))
