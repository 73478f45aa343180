"""The xatlas child process of :func:`napari_tissue_cartography.uv.uv_atlas`.

Run as a script, ``python -P _xatlas_child.py IN.npz OUT.npz``: it imports only numpy and
xatlas (not this package), reads the mesh from ``IN.npz``, writes xatlas's vertex map, UV
faces, UVs and atlas size to ``OUT.npz`` and leaves with :func:`os._exit`, so that no
``xatlas.Atlas`` is ever destroyed: xatlas's thread-pool destructor
(``TaskScheduler::~TaskScheduler``) can deadlock when an Atlas is destroyed soon after its
worker threads start (seen on a loaded 2-core machine: the interpreter hung for good).
"""

import os
import sys


def run(src: str, dst: str) -> None:
    """Generate the atlas of the mesh in ``src`` (``vertices`` + ``faces``, or ``uv`` + ``faces``
    for packing existing charts) and save it to ``dst``."""
    import numpy as np
    import xatlas

    with np.load(src) as d:
        po = xatlas.PackOptions()
        po.padding, po.resolution, po.bilinear = int(d["padding"]), int(d["resolution"]), True
        atlas = xatlas.Atlas()
        if "uv" in d:
            atlas.add_uv_mesh(d["uv"], d["faces"])
        else:
            atlas.add_mesh(d["vertices"], d["faces"])
    atlas.generate(pack_options=po)
    vmap, idx, uvs = atlas[0]
    np.savez(dst, vmap=vmap, idx=idx, uvs=uvs, size=np.array([atlas.width, atlas.height]))
    # keep a reference until os._exit: never run the Atlas's destructor
    run.atlas = atlas


if __name__ == "__main__":
    status = 0
    try:
        run(sys.argv[1], sys.argv[2])
    except BaseException:  # report anything (the parent shows the last lines), then leave without destructors
        import traceback

        traceback.print_exc()
        status = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
