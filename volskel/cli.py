"""The ``volskel`` command: a thin argparse layer over the library's stages (``volskel.commands``).

Every user-facing failure is a :class:`volskel.errors.VolskelError`, printed on one line with
exit code 2; outputs are written atomically, so a failed run leaves no partial file.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from . import __version__
from .errors import VolskelError


class _Parser(argparse.ArgumentParser):
    """Usage errors on one line, exit code 2 (subcommand parsers inherit the class)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    from . import commands

    parser = _Parser(
        prog="volskel",
        description="Animation skeletons for 3D character meshes (volumetric networks, Xu et al. 3DV 2019).")
    parser.add_argument("--version", action="version", version=f"volskel {__version__}")
    common = _Parser(add_help=False)
    common.add_argument("-v", "--verbose", action="store_true", help="print the time of each stage")
    common.add_argument("--debug", action="store_true", help="show full tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for register in commands.REGISTRY:
        register(sub, common)
    return parser


def _one_line(text: str) -> str:
    """``text`` with its control characters escaped (a file name may hold a newline)."""
    return text if text.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    t0 = time.perf_counter()
    try:
        from .util import check_interrupted, install_interrupt_handler

        install_interrupt_handler()
        code = args.func(args)
        check_interrupted()
    except VolskelError as exc:
        print(f"volskel: error: {_one_line(str(exc))}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("volskel: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader left (`volskel score ... | head`): not an error of ours
        try:  # later writes and the exit's flush go nowhere instead of failing again
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # stdout is not a file (a test's capture)
            pass
        return 141  # 128 + SIGPIPE, as a shell reports a pipeline's writer
    except MemoryError:
        print("volskel: error: out of memory (try a smaller --grid)", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line unless --debug, never a traceback by default
        if getattr(args, "debug", False):
            raise
        first = str(exc).splitlines()[0] if str(exc) else ""
        print(f"volskel: internal error: {type(exc).__name__}: {_one_line(first)} (rerun with --debug for details)",
              file=sys.stderr)
        return 1
    if getattr(args, "verbose", False):
        print(f"volskel {args.command}: {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return code or 0


def run() -> None:
    """The console command (``volskel``, ``python -m volskel``): :func:`main`, then exit.

    The interpreter's own teardown (freeing every module, array and onnxruntime's thread pool)
    took 0.1-0.2 s of a one-mesh predict, after its files were written. Every output is written
    and closed by then, so the process leaves at once, unless a child process or a non-daemon
    thread still runs: those get the normal exit, which waits for them. After Ctrl-C (130) it
    leaves at once in any case: no output is half-written (every one is renamed into place
    whole), and a helper thread's remaining work would be thrown away anyway."""
    import threading

    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`volskel ... | head -1`): nothing left to say
            pass
    busy = code != 130 and any(t is not threading.main_thread() and not t.daemon for t in threading.enumerate())
    if not busy and code != 130 and "multiprocessing" in sys.modules:
        busy = bool(sys.modules["multiprocessing"].active_children())
    if busy:
        sys.exit(code)
    os._exit(code)
