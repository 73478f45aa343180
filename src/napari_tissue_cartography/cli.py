"""The ``ntc`` command line: the demo pipeline, single projections and batch jobs.

Run ``ntc --help`` or ``ntc <command> --help``. Everything here is a thin layer over the
library functions; a failure exits with status 2 and a one-line message naming the problem.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import InputError, TissueCartographyError

__all__ = ["main", "build_parser"]


def _size(text: str):
    """argparse type of ``--size``: ``N`` or ``HxW`` (also ``H,W``)."""
    parts = text.lower().replace("x", ",").split(",")
    try:
        vals = [int(p) for p in parts if p.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"size: expected N or HxW, got {text!r}") from None
    if len(vals) == 1:
        return vals[0]
    if len(vals) == 2:
        return tuple(vals)
    raise argparse.ArgumentTypeError(f"size: expected N or HxW, got {text!r}")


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

            from .viewer import show_pipeline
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
    from ._project import project

    vol = io.read_volume(args.volume, spacing=args.spacing)
    mesh = io.read_mesh(args.mesh)
    proj = project(vol, mesh, args.size, offsets=tuple(args.offsets), grid=args.grid)
    out = Path(args.out)
    if args.btc:
        paths = io.write_projection_btc(proj, out, overwrite=args.overwrite)
    else:
        paths = io.write_projection(proj, out, overwrite=args.overwrite, png=args.png, png_bits=args.png_bits)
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


# ---------------------------------------------------------------------------------------------
# movies: ntc batch, ntc transfer
# ---------------------------------------------------------------------------------------------
# the transfer methods, spelled here so that building the parser imports no geometry code
_TRANSFER_METHODS = ("rigid", "shrinkwrap", "conformal", "affine")


def _cli_qc_thresholds(args) -> dict | None:
    """QC limits in µm from ``--max-mean-distance`` / ``--max-hausdorff`` (None: the defaults)."""
    thr = {}
    for opt, key in (("max_mean_distance", "max_mean_distance_um"), ("max_hausdorff", "max_hausdorff_um")):
        val = getattr(args, opt, None)
        if val is not None:
            if not val > 0:
                raise InputError(f"--{opt.replace('_', '-')}: expected a positive distance in µm, got {val}")
            thr[key] = float(val)
    return thr or None


def _transfer_options(args) -> dict:
    kw = {}
    if getattr(args, "max_rigid_distance", None) is not None:
        kw["max_rigid_distance"] = args.max_rigid_distance
    if getattr(args, "no_scale", False):
        kw["scale"] = False
    return kw


def _cmd_batch(args) -> int:
    """Handler of ``ntc batch``: project a movie into one OME-Zarr store (``--out name.ome.zarr``)
    or one tif per frame (``--out folder``), with the QC table."""
    recipe = None
    if args.recipe:
        p = Path(args.recipe)
        if not p.is_file():
            raise InputError(f"--recipe: file not found: {p}")
        try:
            import json

            recipe = json.loads(p.read_text())
        except json.JSONDecodeError as e:
            raise InputError(f"--recipe: {p} is not valid JSON ({e})") from e
    if args.meshes is None and recipe is None:
        raise InputError("--meshes or --recipe: one of them is required")
    from .batch import batch_project, console_progress

    store = str(args.out).rstrip("/\\").lower().endswith(".zarr")
    if not store and (args.workers is not None or args.scheduler is not None):
        raise InputError("--workers / --scheduler: need a movie store, --out NAME.ome.zarr")
    where = dict(out=args.out, resume=args.resume, ngff=args.ngff) if store else dict(out_dir=args.out)
    if args.workers is not None:
        if args.workers < 1:
            raise InputError(f"--workers: expected a positive number of worker processes, got {args.workers}")
        where["scheduler"] = args.workers
    elif args.scheduler is not None:
        where["scheduler"] = args.scheduler
    res = batch_project(
        args.volumes if len(args.volumes) > 1 else args.volumes[0],
        None if args.meshes is None else (args.meshes if len(args.meshes) > 1 else args.meshes[0]),
        args.reference,
        stack=False,
        key_frame=args.key_frame,
        size=args.size,
        offsets=tuple(args.offsets),
        grid=args.grid,
        method=args.method,
        recipe=recipe,
        spacing=args.spacing,
        overwrite=args.overwrite,
        transfer_options=_transfer_options(args),
        qc_thresholds=_cli_qc_thresholds(args),
        progress=console_progress(quiet=args.quiet),
        **where,
    )
    bad = res.qc[~res.qc["ok"].astype(bool)] if res.qc is not None else []
    counts = (res.metadata or {}).get("counts") or {}
    extra = f" ({', '.join(f'{k} {v}' for k, v in counts.items())})" if counts else ""
    print(f"{len(res.qc)} frames, {len(bad)} flagged{extra}; outputs in {args.out}" + ("" if store else " (qc.csv)"))
    for _, r in getattr(bad, "iterrows", lambda: [])():
        print(f"  frame {int(r['frame'])}: {r['reason']}")
    return 1 if len(bad) else 0


def _cmd_transfer(args) -> int:
    """Handler of ``ntc transfer``: reference + targets → transferred OBJs + qc.csv/qc.svg."""
    targets = args.targets if len(args.targets) > 1 else args.targets[0]
    kw = _transfer_options(args)
    from .batch import transfer_meshes

    meshes, table, files = transfer_meshes(
        args.reference,
        targets,
        key_frame=args.key_frame,
        mode=args.mode,
        method=args.method,
        out_dir=args.out,
        overwrite=args.overwrite,
        qc_thresholds=_cli_qc_thresholds(args),
        progress=None if args.quiet else (lambda d, t, row: print(f"[{d}/{t}] frame {row['frame']}: "
                                                                  f"{'ok' if row['ok'] else 'FAILED ' + row['reason']}",
                                                                  flush=True)),
        **kw,
    )
    bad = table[~table["ok"].astype(bool)]
    print(f"{len(table)} targets, {len(bad)} flagged; {len(files)} files written to {args.out}")
    return 1 if len(bad) else 0


def _add_transfer_args(p) -> None:
    p.add_argument("--no-scale", action="store_true", help="rigid step without uniform scaling")
    p.add_argument("--max-rigid-distance", type=float, default=None, help="µm; refuse frames farther after alignment")
    p.add_argument("--max-mean-distance", type=float, default=None,
                   help="µm; QC: flag frames whose mean distance to their surface is larger "
                        "(default: 0.1 x the target's mean edge length)")
    p.add_argument("--max-hausdorff", type=float, default=None,
                   help="µm; QC: flag frames whose Hausdorff distance is larger (default: 1 edge length)")


def _add_batch_commands(subparsers) -> None:
    """The ``batch`` and ``transfer`` subcommands."""
    b = subparsers.add_parser(
        "batch",
        help="project a time-lapse: carry a reference UV map through the frames, one tif per frame",
        description="Project a movie frame by frame. Example: ntc batch --volumes 'frames/*.tif' "
        "--meshes 'meshes/*.obj' --reference ref_uv.obj --size 1024 --offsets -2 0 2 --out outdir",
    )
    b.add_argument("--volumes", nargs="+", required=True, help="volume files or a quoted glob, one per frame")
    b.add_argument("--meshes", nargs="+", default=None, help="mesh files (OBJ, µm) or a quoted glob, one per frame")
    b.add_argument("--recipe", default=None,
                   help="JSON file {'segment': {...}, 'marching_cubes': {...}} to mesh each volume")
    b.add_argument("--reference", default=None,
                   help="OBJ with the UV map on the key frame (default: each frame's own UV)")
    b.add_argument("--key-frame", type=int, default=0, help="frame index of the reference (default: %(default)s)")
    b.add_argument("--size", type=_size, default=1024, help="N or HxW pixels (default: %(default)s)")
    b.add_argument("--offsets", type=float, nargs="+", default=[0.0], help="µm along the normals")
    b.add_argument("--grid", choices=["center", "btc"], default="center")
    b.add_argument("--method", choices=list(_TRANSFER_METHODS), default="shrinkwrap")
    b.add_argument("--spacing", type=float, nargs=3, default=None, help="µm per voxel Z Y X (overrides the files)")
    _add_transfer_args(b)
    b.add_argument("--out", required=True,
                   help="NAME.ome.zarr: one movie store (projection, per-frame positions/normals/meshes, QC); "
                        "else a folder with one tif per frame")
    w = b.add_mutually_exclusive_group()
    w.add_argument("--workers", type=int, default=None, help="project on N local worker processes (dask LocalCluster)")
    w.add_argument("--scheduler", default=None, help="address of a running dask scheduler (a cluster)")
    b.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="continue an interrupted store, skipping complete frames (default: %(default)s)")
    b.add_argument("--ngff", choices=["0.4", "0.5"], default="0.5", help="OME-Zarr version of a new store")
    b.add_argument("--overwrite", action="store_true")
    b.add_argument("--quiet", action="store_true")
    b.set_defaults(func=_cmd_batch)

    t = subparsers.add_parser(
        "transfer",
        help="carry a reference UV mesh onto target meshes: transferred OBJs + qc.csv",
        description="Example: ntc transfer --reference initial_uv.obj --targets 'meshes/*.obj' --out wrapped",
    )
    t.add_argument("--reference", required=True, help="OBJ with the UV map")
    t.add_argument("--targets", nargs="+", required=True, help="target OBJ files or a quoted glob")
    t.add_argument("--key-frame", type=int, default=0, help="chain mode: target index the reference lies on")
    t.add_argument("--mode", choices=["chain", "direct"], default="chain",
                   help="chain: frame k -> k±1 -> ...; direct: reference onto each target")
    t.add_argument("--method", choices=list(_TRANSFER_METHODS), default="shrinkwrap")
    _add_transfer_args(t)
    t.add_argument("--out", required=True, help="output folder")
    t.add_argument("--overwrite", action="store_true")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=_cmd_transfer)


def _cmd_replay(args) -> int:
    """Redo a saved GUI session headless and write what it made."""
    import re

    from . import io
    from .pipeline import replay_session
    from .types import Mesh, Projection

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} is a file; give a folder")
    progress = None if args.quiet else (lambda d, t, m: print(f"[{d}/{t}] {m}", flush=True))
    objects = replay_session(args.session, progress=progress)
    made = [(n, o) for n, o in objects.items() if isinstance(o, (Mesh, Projection))]
    if not made:
        raise InputError(f"{args.session}: the session makes no surface or projection")

    def safe(name):
        return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "result"

    targets = []
    for name, obj in made:
        stem = out / safe(name)
        targets.append((obj, stem.with_suffix(".obj") if isinstance(obj, Mesh) else out / f"{safe(name)}.tif"))
    if not args.overwrite:  # refuse before writing anything
        from .io.projection import projection_paths

        for obj, p in targets:
            for q in ([p] if isinstance(obj, Mesh) else list(projection_paths(p).values())):
                if q.exists():
                    raise InputError(f"{q}: exists; pass --overwrite to replace it")
    out.mkdir(parents=True, exist_ok=True)
    for obj, p in targets:
        if isinstance(obj, Mesh):
            io.write_obj(obj, p, overwrite=args.overwrite)
        else:
            io.write_projection(obj, p, overwrite=args.overwrite)
        print(f"wrote {p}")
    return 0


def _cmd_doctor(args) -> int:
    import json

    from ._doctor import collect, format_report

    info = collect(gl_timeout=args.gl_timeout)
    print(json.dumps(info, indent=2) if args.json else format_report(info))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``ntc`` argument parser: one subcommand per task (``ntc --help`` lists them)."""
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
    pr.add_argument("mesh", help="mesh with a UV map (OBJ, PLY, OFF), µm, (Z, Y, X) order")
    pr.add_argument("--out", required=True, help="output tif path")
    pr.add_argument("--size", type=_size, default=1024)
    pr.add_argument("--offsets", type=float, nargs="+", default=[0.0], help="µm along the normals")
    pr.add_argument("--spacing", type=float, nargs=3, default=None, help="µm per voxel Z Y X (overrides the file)")
    pr.add_argument("--grid", choices=["center", "btc"], default="center")
    pr.add_argument("--btc", action="store_true", help="write btc's file layout")
    pr.add_argument("--png", action="store_true",
                    help="also write PNG textures for Blender (one per channel and layer, row 0 at v = 1)")
    pr.add_argument("--png-bits", type=int, choices=[8, 16], default=8, help="bits per PNG pixel")
    pr.add_argument("--overwrite", action="store_true")
    pr.set_defaults(func=_cmd_project)

    i = sub.add_parser("info", help="summarise a mesh (quality report) or a volume")
    i.add_argument("path")
    i.set_defaults(func=_cmd_info)

    rp = sub.add_parser("replay", help="redo a saved napari session (its _session.json) without a viewer",
                        description="Example: ntc replay results/tissue_session.json --out replayed")
    rp.add_argument("session", help="session file written by the Save widget")
    rp.add_argument("--out", required=True, help="output folder: one OBJ per surface, one tif set per projection")
    rp.add_argument("--overwrite", action="store_true")
    rp.add_argument("--quiet", action="store_true")
    rp.set_defaults(func=_cmd_replay)

    dr = sub.add_parser("doctor", help="what is installed (versions, Qt, OpenGL, numba cache, data paths): paste it into a bug report")
    dr.add_argument("--json", action="store_true", help="print the facts as JSON")
    dr.add_argument("--gl-timeout", type=float, default=30.0, help="seconds the OpenGL probe may take (default: %(default)s)")
    dr.set_defaults(func=_cmd_doctor)

    _add_batch_commands(sub)
    return p


def _one_line(exc: BaseException) -> str:
    """The message of an expected error as one line (an OSError with its path and reason)."""
    if isinstance(exc, OSError) and not isinstance(exc, TissueCartographyError):
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        what = exc.strerror or str(exc) or type(exc).__name__
        return f"{where}{what}"
    if isinstance(exc, MemoryError):
        return "not enough memory (" + (str(exc) or "MemoryError") + "); try a smaller size or fewer workers"
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv=None) -> int:
    """Run the ``ntc`` command line; returns the exit status.

    0 success; 1 a batch job finished with flagged frames; 2 an error (one line on stderr:
    bad input, a file problem, a failed computation, not enough memory); 130 interrupted.
    Anything else is a bug and keeps its traceback.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (TissueCartographyError, OSError, MemoryError) as exc:
        print(f"ntc {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ntc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
