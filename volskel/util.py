"""Small shared helpers: atomic file writes, stage timing, progress bars."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator


def shown(path) -> str:
    """A file name for a one-line message: as given, or quoted with its control characters
    escaped where it holds any (a name with a newline would otherwise break the line)."""
    text = str(path)
    return text if text.isprintable() else repr(text)


def check_targets(targets, inputs=()) -> list[Path]:
    """Refuse (InputError), before any work, outputs that cannot all be written: a target that is
    a folder, under a file, an input (by its real path) or another target. Returns them as Paths."""
    from .errors import InputError

    targets = [Path(t) for t in targets]
    real_inputs = {Path(i).resolve() for i in inputs}
    seen = set()
    for t in targets:
        if t.is_dir():
            raise InputError(f"cannot write {shown(t)}: it is a folder")
        blocking = next((p for p in t.parents if p.exists() and not p.is_dir()), None)
        if blocking is not None:
            raise InputError(f"cannot write {shown(t)}: {shown(blocking)} is a file, not a folder")
        real = t.resolve()
        if real in real_inputs:
            raise InputError(f"{shown(t)} is an input: choose another output")
        if real in seen:
            raise InputError(f"{shown(t)} is named twice as an output")
        seen.add(real)
    return targets


TEMPORARY_SUFFIX = ".tmp"


def leftover_temporaries(path: str | os.PathLike) -> list[Path]:
    """The temporary files :func:`atomic_paths` made for ``path`` and a killed process left
    (``.NAME.*.tmpEXT`` beside it), and those of its temporaries (``..NAME.*.tmpEXT.*.tmpEXT``:
    the predict command writes each output to a temporary that the format's own atomic writer
    writes to a temporary in turn)."""
    import glob
    import re

    path = Path(path)
    end = TEMPORARY_SUFFIX + path.suffix
    ours = re.compile(r"\.+" + re.escape(path.name) + r"\..+" + re.escape(end))
    found = path.parent.glob(f"*{glob.escape(path.name)}.*{glob.escape(end)}")
    return sorted(p for p in found if ours.fullmatch(p.name))


@contextlib.contextmanager
def atomic_paths(paths) -> Iterator[list[Path]]:
    """Yield a temporary path beside each of ``paths``; rename them onto ``paths`` only if the
    block succeeds. A crash, an error or Ctrl-C inside the block leaves none of them written,
    and no temporary file behind.
    """
    from .errors import InputError

    paths = check_targets(paths)
    made = []
    try:
        for path in paths:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX + path.suffix, dir=path.parent)
            except OSError as exc:  # read-only, no space, no permission
                raise InputError(f"cannot write {shown(path)}: {exc.strerror or exc}") from None
            os.close(fd)
            made.append(Path(tmp))
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs should get the usual permissions
        yield list(made)
        for tmp, path in zip(made, paths):
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise InputError(f"cannot write {shown(path)}: {exc.strerror or exc}") from None
    finally:
        for tmp in made:
            if tmp.exists():
                tmp.unlink()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds
    (:func:`atomic_paths` for one file)."""
    with atomic_paths([path]) as (tmp,):
        yield tmp


@contextlib.contextmanager
def quiet_stderr() -> Iterator[None]:
    """Silence file descriptor 2 inside the block: what a C/C++ library prints there itself
    (libigl's ``readOBJ()`` warns once per line it skips: 1,400 lines for a binary file) would
    otherwise break the command line's one-line errors. Python's own ``sys.stderr`` is flushed
    first, and everything returns as it was when the block ends."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no descriptor 2 to redirect (an embedding host)
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


_INTERRUPTED = []  # set by the command line's SIGINT handler


def install_interrupt_handler() -> None:
    """Ctrl-C raises KeyboardInterrupt as usual, and is also remembered: an interrupt that lands
    where Python only prints it ("Exception ignored in ...": a finalizer, a callback) would
    otherwise let a batch go on writing rigs. :func:`check_interrupted` raises it again."""
    import signal

    def interrupted(signum, frame):
        _INTERRUPTED.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupted)
    default_hook = sys.unraisablehook

    def quiet_interrupts(unraisable):
        # a Ctrl-C that lands in a hook Python cannot raise from (logging's lock release around a
        # worker's fork, a finalizer) is remembered above: no "Exception ignored" traceback for it
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            default_hook(unraisable)

    sys.unraisablehook = quiet_interrupts


def check_interrupted() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came, even where its first raising was swallowed."""
    if _INTERRUPTED:
        raise KeyboardInterrupt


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


def int_in(lo: int, hi: int):
    """An argparse type: an integer in lo..hi."""
    import argparse

    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if not lo <= x <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got {text}")
        return x

    return parse


def available_memory() -> int | None:
    """Bytes of memory this machine can give now (Linux's MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_grid_fits(n: int, bytes_per_voxel: int, option: str = "--grid") -> None:
    """Refuse (InputError) an n³ grid whose work needs more memory than the machine has free,
    before anything is allocated. ``bytes_per_voxel``: the stage's measured peak per voxel."""
    from .errors import InputError

    need, free = n ** 3 * bytes_per_voxel, available_memory()
    if free is not None and need > free:
        raise InputError(f"{option} {n} needs about {need / 2**30:.1f} GiB of memory and {free / 2**30:.1f} GiB "
                         f"is free: use a smaller {option}")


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
