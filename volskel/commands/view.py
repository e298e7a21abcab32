"""``volskel view FILE`` and ``volskel serve``: the local web viewer."""

from __future__ import annotations

from pathlib import Path


def _run(args, initial: Path | None) -> int:
    from ..errors import InputError
    from ..model.runtime import MANY_PASSES, Predictor, detail_model_path
    from ..viewer.app import serve

    if initial is not None and not initial.is_file():
        raise InputError(f"no such file: {initial}")
    predictor = Predictor(args.weights, meshes=MANY_PASSES)
    detail = Predictor(detail_model_path(args.detail), meshes=MANY_PASSES) if args.detail else None
    serve(predictor, initial, port=args.port, open_browser=not args.no_browser, detail=detail)
    return 0


def cmd_view(args) -> int:
    return _run(args, Path(args.file))


def cmd_serve(args) -> int:
    return _run(args, None)


def port_number(text: str) -> int:
    import argparse

    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 1..65535, got {port}")
    return port


def register(sub, common) -> None:
    for name, help_text, fn in (("view", "open a mesh in the local web viewer", cmd_view),
                                ("serve", "start the local web viewer (drag and drop meshes into it)", cmd_serve)):
        p = sub.add_parser(name, parents=[common], help=help_text,
                           description=f"{help_text[0].upper()}{help_text[1:]}: a page on http://127.0.0.1:PORT/ with "
                                       "the mesh, its joints and bones, the granularity slider, a GLB download and a "
                                       "pose preview. Bound to localhost only.")
        if name == "view":
            p.add_argument("file", help="a mesh file")
        p.add_argument("--port", type=port_number, default=8765, help="port on 127.0.0.1 (default 8765)")
        p.add_argument("--weights", help="model (default: the shipped one)")
        p.add_argument("--detail", metavar="MODEL", nargs="?", const="shipped",
                       help="experimental: add the detail stage (see volskel predict --help)")
        p.add_argument("--no-browser", action="store_true", help="do not open a browser")
        p.set_defaults(func=fn)
