"""Using this machine's other cores: a helper thread for work that releases the GIL (Embree's
rays, onnxruntime, torch, numpy), and forked processes for work that holds it (scikit-fmm)."""

from __future__ import annotations

import mmap
import os
import sys
import warnings
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Callable

import numpy as np


def cpu_budget() -> int:
    """Cores this process may use: ``OMP_NUM_THREADS`` when set (a ``predict --jobs`` worker's
    share of the machine), else the CPUs it may run on. Also what scipy's tree queries get as
    ``workers``: their -1 means every CPU of the machine, whatever a worker's share."""
    try:
        share = int(os.environ.get("OMP_NUM_THREADS", ""))
        if share >= 1:
            return share
    except ValueError:
        pass
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


#: Meshes a --jobs worker must have, at least, before a folder gets one per core: each pays the
#: start-up (imports, model) again. A folder of copies of the example, on 2 cores, alternating
#: (2026-12-21): 2 meshes 3.4-3.6 s with two processes against 3.6-3.9 s with one, 4 meshes
#: 5.4 s against 6.0-6.1 s, 10 meshes 9.6-11.4 s against 11.8-14.4 s.
MESHES_PER_JOB = 2


def batch_jobs(meshes: int, cores: int | None = None) -> int:
    """The processes a folder of ``meshes`` gets by default: one per core (:func:`cpu_budget`),
    as long as each has ``MESHES_PER_JOB`` meshes or more; else one."""
    cores = cpu_budget() if cores is None else cores
    return max(1, min(cores, meshes // MESHES_PER_JOB))


def cores_per_job(jobs: int) -> int:
    """Threads for each of ``jobs`` worker processes: this process's budget shared out, at least 1
    (the CPU set, not the host's cores: a container limited to 2 of 16 cores gets 1 each for 2)."""
    return max(1, cpu_budget() // jobs)


class Beside:
    """``with Beside() as beside: later = beside.submit(fn, *args)``: ``fn`` runs on a helper
    thread while this one goes on, when this process has a core to spare (:func:`cpu_budget`);
    otherwise at once, here. Either way ``later.result()`` returns its value or raises its error.

    Two helper threads: the work handed to them releases the GIL (ray casts, tree queries), and
    with one, a task submitted behind a long one waited for it while this thread sat idle at the
    end (the features' shape diameter behind the symmetry: 30-45 ms of a prediction on 2 cores)."""

    HELPERS = 2

    def __init__(self):
        self.pool = (ThreadPoolExecutor(self.HELPERS, thread_name_prefix="volskel-beside") if cpu_budget() > 1
                     else None)

    def submit(self, fn: Callable, *args, **kwargs) -> Future:
        if self.pool is not None:
            return self.pool.submit(fn, *args, **kwargs)
        done: Future = Future()
        try:
            done.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # kept for .result(), as a thread's would be
            done.set_exception(exc)
        return done

    def __enter__(self) -> "Beside":
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True)


def can_fork() -> bool:
    """fork() is safe enough here only on Linux (macOS's system libraries are not fork-safe)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


class Forked:
    """``Forked(fn, shape)``: ``fn()``, an array of ``shape``, computed in a forked child while
    this process goes on; ``.result()`` waits for it (a copy in this process's memory).

    For work that holds the GIL (scikit-fmm's fast marching does, for a whole march), which
    threads cannot overlap. The child writes into a shared anonymous mapping and leaves with
    ``os._exit``. Without a core to spare (:func:`cpu_budget`), off Linux, or when the child
    fails, ``fn`` runs here at ``.result()``, so the value never depends on the child.
    """

    def __init__(self, fn: Callable[[], np.ndarray], shape: tuple, dtype=np.float64):
        self.fn, self.shape, self.dtype, self.pid, self.value = fn, tuple(shape), np.dtype(dtype), None, None
        if not (can_fork() and cpu_budget() > 1):
            return
        self.shared = mmap.mmap(-1, max(1, int(np.prod(self.shape)) * self.dtype.itemsize))  # MAP_SHARED
        try:
            with warnings.catch_warnings():  # Python 3.12+ warns of fork() beside threads: the child runs only fn
                warnings.simplefilter("ignore", DeprecationWarning)
                pid = os.fork()
        except OSError:
            return
        if pid == 0:  # the child: the value, then leave without running the parent's cleanup
            code = 1
            try:
                self._view()[...] = fn()
                code = 0
            finally:
                os._exit(code)
        self.pid = pid

    def _view(self) -> np.ndarray:
        return np.frombuffer(self.shared, self.dtype, int(np.prod(self.shape))).reshape(self.shape)

    def result(self) -> np.ndarray:
        if self.value is None and self.pid is not None:
            _, status = os.waitpid(self.pid, 0)
            self.pid = None
            if status == 0:
                self.value = self._view().copy()
            self.shared.close()
        if self.value is None:  # no child, or it failed
            self.value = np.asarray(self.fn(), self.dtype).reshape(self.shape)
        return self.value

    def __del__(self):  # never asked for (an error came first): reap the child, leave no zombie
        if self.pid is not None:
            try:
                os.waitpid(self.pid, 0)
            except OSError:
                pass


def forked_rows(row: Callable[[int], np.ndarray], n: int, width: int, processes: int = 2) -> np.ndarray:
    """(n, width) float64 whose row i is ``row(i)`` ((width,) values), computed in up to
    ``processes`` processes: this one and :class:`Forked` children, each taking every
    ``processes``-th row."""
    processes = max(1, min(processes, n))

    def rows(k: int) -> Callable[[], np.ndarray]:
        return lambda: np.stack([np.asarray(row(i), np.float64) for i in range(k, n, processes)])

    children = {k: Forked(rows(k), (len(range(k, n, processes)), width)) for k in range(1, processes)}
    out = np.zeros((n, width))
    if n:
        out[0::processes] = rows(0)()
    for k, child in children.items():
        out[k::processes] = child.result()
    return out
