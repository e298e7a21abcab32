"""Small shared helpers: atomic file writes, stage timing, progress bars."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    A crash or error inside the block never leaves a half-written ``path`` behind.
    """
    from .errors import InputError

    path = Path(path)
    if path.is_dir():
        raise InputError(f"cannot write {path}: it is a folder")
    blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise InputError(f"cannot write {path}: {blocking} is a file, not a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    except OSError as exc:  # read-only, a file where a folder should be, no space, no permission
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs should get the usual permissions
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


class Timer:
    """Collects wall-clock seconds per named stage; ``with timer('sdf'): ...``."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0

    def call(self, name: str, fn, *args, **kwargs):
        """``fn(*args, **kwargs)``, timed as ``name`` (for work handed to another thread)."""
        with self(name):
            return fn(*args, **kwargs)

    def report(self, stream=sys.stderr) -> None:
        total = sum(self.seconds.values())
        for name, s in self.seconds.items():
            print(f"  {name:<22s} {s:7.3f} s", file=stream)
        print(f"  {'total':<22s} {total:7.3f} s", file=stream)


def progress(iterable=None, **kwargs):
    """A tqdm progress bar on stderr that hides itself when stderr is not a terminal-friendly stream."""
    kwargs.setdefault("file", sys.stderr)
    kwargs.setdefault("dynamic_ncols", True)
    kwargs.setdefault("disable", None)  # None: disabled automatically on non-TTY
    from tqdm.auto import tqdm  # here, not at the top: `volskel --help` stays light

    return tqdm(iterable, **kwargs)


def number_in(lo: float, hi: float, lo_open: bool = True, hi_open: bool = False):
    """An argparse type: a finite float in the interval lo..hi (open or closed at each end)."""
    import argparse
    import math

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)
        if not ok:
            interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
            raise argparse.ArgumentTypeError(f"must be a number in {interval}, got {text}")
        return x

    return parse


def int_at_least(lo: int):
    """An argparse type: an integer ≥ ``lo``."""
    import argparse

    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if x < lo:
            raise argparse.ArgumentTypeError(f"must be an integer ≥ {lo}, got {text}")
        return x

    return parse
