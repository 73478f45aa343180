"""Sample data: the synthetic embryo (two channels, µm voxels) and a ready mesh with a UV map.

Both come from :mod:`napari_tissue_cartography.datasets` (generated, no download) and overlay
exactly: the Image layers have ``scale = spacing``, the Surface layer is in µm (scale 1).
"""

from __future__ import annotations

from functools import lru_cache

from .. import datasets
from ._layers import mesh_to_surface_tuple, volume_to_layer_tuples
from ._steps import HISTORY_KEY

__all__ = ["embryo_sample", "embryo_mesh_sample"]


@lru_cache(maxsize=1)
def _embryo():
    # generating takes about a second; cache it for repeated opening (tests, tutorials)
    return datasets.synthetic_embryo()


def embryo_sample() -> list[tuple]:
    """Synthetic embryo: "membrane" and "nuclei" Image layers, (56, 128, 72) voxels of (2, 1.5, 1.5) µm."""
    vol = _embryo()
    tuples = volume_to_layer_tuples(vol)
    # a session record, so that a session started from the sample replays (pipeline.replay_session)
    record = dict(step="load_sample", dataset="synthetic_embryo", names=[t[1]["name"] for t in tuples])
    for t in tuples:
        t[1]["metadata"]["ntc_source"] = "napari_tissue_cartography.datasets.synthetic_embryo()"
        t[1]["metadata"][HISTORY_KEY] = [record]
    return tuples


def embryo_mesh_sample() -> list[tuple]:
    """The embryo's surface (an ellipsoid, µm) with a latitude-longitude UV map, as a Surface layer."""
    mesh = datasets.embryo_mesh()
    t = mesh_to_surface_tuple(mesh, "embryo mesh")
    t[1].setdefault("metadata", {})[HISTORY_KEY] = [dict(step="load_sample", dataset="embryo_mesh", names=[t[1]["name"]])]
    return [t]
