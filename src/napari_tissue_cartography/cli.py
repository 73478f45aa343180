"""The ``ntc`` command line: the demo pipeline, single projections and batch jobs.

Run ``ntc --help`` or ``ntc <command> --help``. Everything here is a thin layer over the
library functions; a failure exits with status 2 and a one-line message naming the problem.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .batch import _size_arg as _size  # one parser for N / HxW sizes
from .errors import TissueCartographyError

__all__ = ["main", "build_parser"]


def _cmd_demo(args) -> int:
    from .demo import run_demo

    show = args.show
    if show is None:
        show = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform in (
            "darwin",
            "win32",
        )
    result = run_demo(args.out, size=args.size, overwrite=True, verbose=True)
    if show:
        try:
            import napari

            from ._napari.scripting import show_pipeline
        except Exception as exc:  # napari or Qt missing: the headless outputs are already written
            print(f"napari could not start ({exc}); outputs are in {args.out}")
            return 0
        viewer = napari.Viewer(title="napari-tissue-cartography demo")
        show_pipeline(viewer, result["volume"], result["mesh"], result["projection"])
        napari.run()
    else:
        print("no display: skipped the napari viewer (pass --show to force it)")
    return 0


def _cmd_project(args) -> int:
    from . import io
    from .project import project

    vol = io.read_volume(args.volume, spacing=args.spacing)
    mesh = io.read_obj(args.mesh)
    proj = project(vol, mesh, args.size, offsets=tuple(args.offsets), grid=args.grid)
    out = Path(args.out)
    if args.btc:
        paths = io.write_projection_btc(proj, out, overwrite=args.overwrite)
    else:
        paths = io.write_projection(proj, out, overwrite=args.overwrite)
    print(f"projection {proj.data.shape} (C, L, H, W) written: {paths}")
    return 0


def _cmd_info(args) -> int:
    from . import io

    p = Path(args.path)
    if p.suffix.lower() == ".obj":
        m = io.read_obj(p)
        from .surface import mesh_quality

        print(m)
        for k, v in mesh_quality(m).items():
            if not hasattr(v, "__len__") or isinstance(v, str):
                print(f"  {k}: {v}")
    else:
        v = io.read_volume(p)
        print(v, v.channel_names)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from ._version import __version__

    p = argparse.ArgumentParser(prog="ntc", description="Tissue cartography from the command line.")
    p.add_argument("--version", action="version", version=f"napari-tissue-cartography {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="run the whole pipeline on the built-in synthetic embryo")
    d.add_argument("--out", default="ntc_demo_output", help="output folder; the outputs of an earlier demo run there are replaced (default: %(default)s)")
    d.add_argument("--size", type=_size, default=512, help="projection size N or HxW (default: %(default)s)")
    g = d.add_mutually_exclusive_group()
    g.add_argument("--show", dest="show", action="store_true", default=None, help="open napari")
    g.add_argument("--no-show", dest="show", action="store_false", help="never open napari")
    d.set_defaults(func=_cmd_demo)

    pr = sub.add_parser("project", help="project a volume onto a mesh's UV map")
    pr.add_argument("volume", help="tif or h5 volume")
    pr.add_argument("mesh", help="OBJ mesh with a UV map, µm, (Z, Y, X) order")
    pr.add_argument("--out", required=True, help="output tif path")
    pr.add_argument("--size", type=_size, default=1024)
    pr.add_argument("--offsets", type=float, nargs="+", default=[0.0], help="µm along the normals")
    pr.add_argument("--spacing", type=float, nargs=3, default=None, help="µm per voxel Z Y X (overrides the file)")
    pr.add_argument("--grid", choices=["center", "btc"], default="center")
    pr.add_argument("--btc", action="store_true", help="write btc's file layout")
    pr.add_argument("--overwrite", action="store_true")
    pr.set_defaults(func=_cmd_project)

    i = sub.add_parser("info", help="summarise a mesh (quality report) or a volume")
    i.add_argument("path")
    i.set_defaults(func=_cmd_info)

    from .batch import register_cli

    register_cli(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (TissueCartographyError, FileNotFoundError, FileExistsError) as exc:
        print(f"ntc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ntc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
