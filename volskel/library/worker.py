"""One worker of a library run: the model loaded once, then mesh after mesh fetched, rigged by
the same code as ``volskel predict`` (:func:`volskel.rigging.rig_file`) and its
files put in DEST, each whole (a local rename, or one object PUT)."""

from __future__ import annotations

import os
import posixpath
import tempfile
import time
from pathlib import Path

from .records import Record
from .sources import Item, filesystem, is_local


def output_names(item: Item, formats: tuple[str, ...], preview: bool) -> list[str]:
    """The files a mesh's rig is written as, relative to DEST: ``<id>.<format>`` (and the PNG)."""
    return [f"{item.id}.{f}" for f in formats] + ([f"{item.id}.png"] if preview else [])


class Rigger:
    """Rigs :class:`Item` s into ``dest`` with ``args`` (the predict command's options: formats,
    granularity, backend, ...). ``threads``: the cores this worker may use; ``meshes``: about how
    many it will rig (the backend ``auto`` picks for that many, as a folder's workers do)."""

    def __init__(self, dest: str, args, threads: int = 1, meshes: int = 1):
        from ..model.runtime import Predictor

        self.dest, self.args = dest.rstrip("/"), args
        self.fs, self.root = filesystem(self.dest)
        self.local = is_local(self.fs)
        self.predictor = Predictor(args.weights, backend=args.backend, device=args.device, threads=threads,
                                   meshes=meshes)

    def pid(self) -> int:
        return os.getpid()

    def rig(self, item: Item, attempt: int = 1) -> Record:
        """Rig one mesh; a bad mesh is a failed :class:`Record` with its one-line error, never an
        exception."""
        from ..rigging import rig_file
        from ..errors import VolskelError
        from ..util import Timer

        t0 = time.perf_counter()
        names = output_names(item, self.args.formats, self.args.preview)
        record = Record(item.id, item.uri, "failed", attempt=attempt)
        try:
            with tempfile.TemporaryDirectory(prefix="volskel-") as tmp:
                src = self._fetch(item, Path(tmp))
                if self.local:
                    targets = [Path(self.root) / n for n in names]
                else:
                    targets = [Path(tmp) / "out" / n for n in names]
                timer = Timer()
                info = rig_file(src, targets[:len(self.args.formats)], self.predictor, self.args, timer)
                if not self.local:
                    with timer("upload"):
                        for t, n in zip(targets, names):
                            self.fs.put_file(str(t), f"{self.root}/{n}")  # one PUT: whole or absent
            record.status, record.outputs, record.joints = "ok", names, int(info["joints"])
            record.stages = dict(info["seconds"])
        except VolskelError as exc:
            record.error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        except Exception as exc:  # a bug on one mesh is that mesh's failure, not the run's
            record.error = f"internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        record.seconds, record.finished = time.perf_counter() - t0, time.time()
        return record

    def _fetch(self, item: Item, tmp: Path) -> Path:
        """A local path of the mesh, named as the source names it (the rig's name comes from it)."""
        fs, path = filesystem(item.uri)
        if is_local(fs):
            return Path(path)
        local = tmp / "in" / posixpath.basename(path)
        local.parent.mkdir(parents=True)
        fs.get_file(path, str(local))
        return local
