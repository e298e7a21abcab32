"""Rig a library on Ray: one actor per worker slot loads the model once and rigs the meshes the
driver streams to it; the driver keeps the run's record (:mod:`volskel.library.records`).

Why actors and a driver loop rather than a Ray Data pipeline: each mesh needs its own timeout,
its own retry when its worker dies, and a row in the record the moment it finishes; Ray Data's
``map_batches`` retries and times out whole batches and writes its output at the end. Ray Core's
actors give all three with one ``ray.wait`` loop, on one machine or a cluster alike.

A run is resumable: a mesh whose latest row says "ok" and whose outputs are all in DEST is skipped;
anything else (never started, failed, half-written when the run died) is rigged again.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

from .records import Record, consolidate, read_rows, write_part
from .sources import Item, filesystem, is_local, list_source
from .worker import Rigger, output_names

#: Rows are flushed to the record at least this often (seconds), and every FLUSH_ROWS rows.
FLUSH_SECONDS = 5.0
FLUSH_ROWS = 1000
#: A mesh whose worker died (not a bad mesh: a lost process, a killed node) is tried this often.
ATTEMPTS = 3


@dataclass
class Summary:
    total: int
    skipped: int
    ok: int
    failed: int
    seconds: float


def pending_items(items: list[Item], dest: str, formats: tuple[str, ...], preview: bool) -> tuple[list[Item], int]:
    """(the items to rig, how many are complete already): complete = the record's latest row is
    "ok" and every one of its outputs exists in DEST."""
    fs, root = filesystem(dest)
    rows = read_rows(fs, root) if fs.exists(root) else {}
    existing = set()
    if rows and fs.exists(root):
        existing = {p[len(root.rstrip("/")) + 1:] for p in fs.find(root)}
    todo = []
    for it in items:
        row = rows.get(it.id)
        names = output_names(it, formats, preview)
        if row and row["status"] == "ok" and set(names) <= set(row["outputs"]) and all(n in existing for n in names):
            continue
        todo.append(it)
    return todo, len(items) - len(todo)


def _ray_init(address: str | None, jobs: int | None):
    """(ray, whether this call connected: then the caller shuts it down, which for a local
    cluster stops its processes too)."""
    import logging

    import ray

    if ray.is_initialized():
        return ray, False
    if address:
        ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
    else:  # a local cluster of this machine's cores
        ray.init(num_cpus=jobs, include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False)
    return ray, True


def _drop_temporaries(fs, root: str, item: Item, args) -> None:
    """Remove what a worker killed while writing ``item`` left in a local DEST (the temporary files
    beside its outputs). On object storage a killed upload leaves nothing: a PUT is whole or absent."""
    if not is_local(fs):
        return
    from pathlib import Path

    from ..util import leftover_temporaries

    for name in output_names(item, args.formats, args.preview):
        for tmp in leftover_temporaries(Path(root) / name):
            tmp.unlink(missing_ok=True)


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_library(source: str, dest: str, args, engine: str = "ray", address: str | None = None,
                jobs: int | None = None, timeout: float | None = None, report=_say) -> Summary:
    """Rig every mesh of ``source`` into ``dest`` (see the module's docstring); ``args``: the
    predict command's options, with ``formats``. ``jobs``: workers (default: one per CPU of the
    cluster). ``timeout``: seconds a mesh may take before its worker is replaced and the mesh
    recorded as failed."""
    if engine != "ray":
        raise ValueError(f"unknown engine {engine!r}")
    import importlib.util

    from ..errors import MissingDependencyError

    missing = [m for m in ("ray", "pyarrow", "fsspec") if importlib.util.find_spec(m) is None]
    if missing:
        raise MissingDependencyError(f"--engine ray needs {', '.join(missing)}: pip install 'volskel[library]'")
    t0 = time.perf_counter()
    fs, root = filesystem(dest)
    if fs.isfile(root):
        from ..errors import InputError
        from ..util import shown

        raise InputError(f"{shown(dest)} is a file: DEST is a folder or a URL prefix")
    items = list_source(source)
    todo, skipped = pending_items(items, dest, args.formats, args.preview)
    fs.makedirs(root, exist_ok=True)
    ok = failed = 0
    if todo:
        ray, connected = _ray_init(address, jobs)
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        slots = min(jobs or cpus, len(todo))
        per = max(1, cpus // slots)  # the cores of each worker: its threads
        Actor = ray.remote(num_cpus=per, max_restarts=0)(Rigger)

        def worker():
            return Actor.remote(dest, args, threads=per, meshes=-(-len(todo) // slots))

        workers = [worker() for _ in range(slots)]
        queue = [(it, 1) for it in reversed(todo)]
        running: dict = {}  # ref -> (worker, item, attempt, started)
        idle = list(workers)
        unflushed: list[Record] = []
        last_flush = last_report = time.monotonic()
        bar = _bar(len(items), skipped)
        try:
            while queue or running:
                while idle and queue:
                    w = idle.pop()
                    it, attempt = queue.pop()
                    running[w.rig.remote(it, attempt)] = (w, it, attempt, time.monotonic())
                done, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
                now = time.monotonic()
                for ref in done:
                    w, it, attempt, _ = running.pop(ref)
                    try:
                        record = ray.get(ref)
                        idle.append(w)
                    except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError,
                            ray.exceptions.ObjectLostError) as exc:
                        idle.append(worker())  # the worker is gone: a new one
                        _drop_temporaries(fs, root, it, args)
                        if attempt < ATTEMPTS:
                            queue.append((it, attempt + 1))
                            continue
                        record = Record(it.id, it.uri, "failed", error=f"worker lost {attempt} times "
                                        f"({type(exc).__name__})", attempt=attempt)
                    unflushed.append(record)
                    ok += record.status == "ok"
                    failed += record.status != "ok"
                    bar.update(1)
                if timeout is not None:
                    for ref, (w, it, attempt, started) in list(running.items()):
                        if now - started > timeout:
                            running.pop(ref)
                            ray.kill(w, no_restart=True)
                            idle.append(worker())
                            _drop_temporaries(fs, root, it, args)
                            unflushed.append(Record(it.id, it.uri, "failed", error=f"timed out after {timeout:g} s",
                                                    seconds=now - started, attempt=attempt))
                            failed += 1
                            bar.update(1)
                if unflushed and (len(unflushed) >= FLUSH_ROWS or now - last_flush >= FLUSH_SECONDS):
                    write_part(fs, root, unflushed)
                    unflushed, last_flush = [], now
                if bar.disable and now - last_report >= 10.0:
                    report(f"rigged {ok + failed + skipped}/{len(items)} ({failed} failed)")
                    last_report = now
        finally:
            write_part(fs, root, unflushed)
            bar.close()
            for w in workers + idle:
                try:
                    ray.kill(w, no_restart=True)
                except Exception:  # already gone
                    pass
            if connected:
                ray.shutdown()
            # every writer of this run is gone now: what a killed one left (this run's, or a run
            # killed before it whose workers outlived its driver for a moment) goes
            for it in todo:
                _drop_temporaries(fs, root, it, args)
    consolidate(fs, root)
    return Summary(len(items), skipped, ok, failed, time.perf_counter() - t0)


def _bar(total: int, done: int):
    from ..util import progress

    return progress(total=total, initial=done, desc="rigging", unit="mesh", disable=None if sys.stderr.isatty() else True)
