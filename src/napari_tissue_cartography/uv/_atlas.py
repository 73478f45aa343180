"""Automatic multi-chart atlases with xatlas (charts, per-chart LSCM, packing), run in a child
process (:mod:`._xatlas_child`)."""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ComputationError, InputError
from ..types import Mesh
from ._common import check_int, check_margin, check_uv_mesh, fix_mirror, normalize_uv, require_topology, with_uv

#: above this many faces :func:`uv_atlas` warns that xatlas will be slow (minutes)
ATLAS_WARN_FACES = 60_000
#: Largest ``resolution`` of :func:`uv_atlas` (texels per side of the packing grid).
MAX_ATLAS_RESOLUTION = 16384


def _xatlas_in_subprocess(arrays: dict, padding: int, resolution: int, what: str):
    """Run xatlas in a child process and return (vmap, idx, uvs, width, height).

    The child (:mod:`._xatlas_child`, run by its path so that it imports only numpy and
    xatlas; ``-P`` keeps its folder off ``sys.path``) writes its result and leaves with
    ``os._exit``, so no Atlas is ever destroyed (its thread-pool destructor can deadlock); a
    hung or crashed child cannot take the caller (or the napari viewer) with it.
    """
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    child = Path(__file__).with_name("_xatlas_child.py")
    with tempfile.TemporaryDirectory(prefix="ntc_xatlas_") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, padding=padding, resolution=resolution, **arrays)
        r = subprocess.run([sys.executable, "-P", str(child), str(src), str(dst)], capture_output=True, text=True)
        if r.returncode != 0 or not dst.exists():
            tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
            raise ComputationError(f"{what}: xatlas failed (exit status {r.returncode}): {' '.join(tail)}")
        with np.load(dst) as out:
            w, h = out["size"].tolist()
            return out["vmap"], out["idx"], out["uvs"], float(w), float(h)
def uv_atlas(mesh: Mesh, pack_only: bool = False, padding: int = 2, resolution: int = 1024, margin: float = 0.0) -> Mesh:
    """Automatic multi-chart atlas with xatlas (charts, per-chart LSCM, packing).

    ``faces`` stay those of the input: xatlas's vertex mapping is used to express its seams
    through ``uv_faces``. Charts that xatlas returns mirrored are mirrored back (in place)
    so the whole atlas has one orientation. xatlas runs in a child process (its thread pool
    can deadlock on destruction; see :func:`_xatlas_in_subprocess`) and is slow on big
    meshes (a 40k-face mesh takes tens of seconds, see docs/benchmarks/uv.md): above
    :data:`ATLAS_WARN_FACES` faces it warns. For large surfaces prefer a seam or tube map.

    Parameters
    ----------
    mesh : Mesh
    pack_only : bool
        Keep the mesh's own UV charts (e.g. from :func:`uv_tube`) and only pack them (scale,
        rotate, translate) with xatlas.
    padding : int
        Texels between charts at ``resolution``.
    resolution : int
        Atlas size in texels that ``padding`` refers to (1 to :data:`MAX_ATLAS_RESOLUTION`).
    margin : float

    Returns
    -------
    Mesh

    Raises
    ------
    InputError
        A bad argument, or (without ``pack_only``) a non-manifold or inconsistently wound mesh.
    ComputationError
        xatlas failed, or changed the faces so that its UVs cannot be mapped back.
    """
    what = "uv_atlas"
    mesh = check_uv_mesh(mesh, f"{what}: mesh")
    if not isinstance(pack_only, (bool, np.bool_)):
        raise InputError(f"{what}: pack_only must be True or False, got {pack_only!r}")
    padding = check_int(padding, "padding", what, minimum=0)
    resolution = check_int(resolution, "resolution", what, minimum=1)
    if resolution > MAX_ATLAS_RESOLUTION:
        # xatlas packs charts onto a resolution² texel grid: a huge one runs for hours (and
        # its chart bitmaps grow with it); refuse before starting the child
        raise InputError(
            f"{what}: resolution must be at most {MAX_ATLAS_RESOLUTION} texels (the atlas is resolution² texels), "
            f"got {resolution}"
        )
    margin = check_margin(margin, what)
    if mesh.n_faces > ATLAS_WARN_FACES:
        warnings.warn(
            f"{what}: xatlas on {mesh.n_faces} faces may take minutes; consider uv_from_seam / uv_tube "
            "or a decimated mesh",
            stacklevel=2,
        )
    if pack_only:
        if not mesh.has_uv:
            raise InputError(f"{what}: pack_only=True needs a mesh with UVs on every face")
        arrays = dict(uv=mesh.uv.astype(np.float32), faces=mesh.uv_faces.astype(np.uint32))
    else:
        # xatlas accepts anything; refuse here what would give a broken atlas (and say why)
        require_topology(mesh.faces, mesh.n_vertices, f"{what}: mesh")
        arrays = dict(vertices=mesh.vertices.astype(np.float32), faces=mesh.faces.astype(np.uint32))
    vmap, idx, uvs, width, height = _xatlas_in_subprocess(arrays, padding, resolution, what)
    idx = idx.astype(np.int64)
    vmap = vmap.astype(np.int64)
    ref = mesh.uv_faces if pack_only else mesh.faces
    if idx.shape != ref.shape or not np.array_equal(vmap[idx], ref):
        raise ComputationError(f"{what}: xatlas changed the face order or connectivity; cannot map its UVs back")
    # xatlas normalises u by the atlas width and v by its height: undo to keep the aspect
    uv = uvs.astype(np.float64) * np.array([width, height], dtype=np.float64)
    if not np.all(np.isfinite(uv)) or not (width > 0 and height > 0):
        raise ComputationError(f"{what}: xatlas returned non-finite UVs (atlas {width:g} x {height:g} texels)")
    uv = fix_mirror(uv, idx, per_chart=True)
    return with_uv(mesh, normalize_uv(uv, margin), idx)