"""The plugin reader opens PLY, STL and OFF meshes as Surface layers (UV kept, as for OBJ)."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from napari_tissue_cartography import datasets, read_mesh
from napari_tissue_cartography.viewer import _reader
from napari_tissue_cartography.viewer._layers import MESH_KEY


@pytest.fixture(scope="module")
def mesh():
    return datasets.ellipsoid_mesh((40, 50, 60), (30, 20, 10), 8, 16)


def test_get_reader_takes_mesh_formats(tmp_path):
    for name in ("a.ply", "a.PLY", "a.stl", "a.STL", "a.off", "a.OFF", "a.obj"):
        assert _reader.get_reader(str(tmp_path / name)) is _reader.read_mesh_layers, name
    assert _reader.read_obj_layers is _reader.read_mesh_layers
    assert _reader.get_reader(str(tmp_path / "a.xyz")) is None


def test_manifest_lists_the_mesh_patterns():
    from npe2 import PluginManifest

    import napari_tissue_cartography

    from pathlib import Path

    man = PluginManifest.from_file(Path(napari_tissue_cartography.__file__).parent / "napari.yaml")
    patterns = {p for r in man.contributions.readers for p in r.filename_patterns}
    assert {"*.ply", "*.stl", "*.off", "*.PLY", "*.STL", "*.OFF"} <= patterns


def test_ply_stl_off_open_through_napari(make_napari_viewer, tmp_path, mesh):
    # the seamed UV map becomes one UV per vertex in PLY: split the seams first (as Blender does)
    from napari_tissue_cartography import split_seams

    flat, _, _ = split_seams(mesh)
    assert len(flat.uv) == flat.n_vertices
    igl.writePLY(str(tmp_path / "e.ply"), flat.vertices, flat.faces, UV=flat.uv)
    igl.writeSTL(str(tmp_path / "e.stl"), mesh.vertices, mesh.faces, True)
    igl.writeOFF(str(tmp_path / "e.off"), mesh.vertices, mesh.faces)
    viewer = make_napari_viewer(show=True)
    (ply,) = viewer.open(str(tmp_path / "e.ply"), plugin="napari-tissue-cartography")
    assert ply._type_string == "surface" and ply.name == "e" and ply.visible
    m = ply.metadata[MESH_KEY]
    assert m.has_uv and np.array_equal(m.uv, flat.uv) and np.array_equal(m.faces, flat.faces)
    assert np.allclose(ply.data[0], flat.vertices) and len(ply.data[1]) == mesh.n_faces
    assert ply.metadata["ntc_source"] == str(tmp_path / "e.ply")
    (stl,) = viewer.open(str(tmp_path / "e.stl"), plugin="napari-tissue-cartography")
    ms = stl.metadata[MESH_KEY]
    # the ellipsoid has one vertex per pole and one ring of 16 per latitude: welded exactly back
    assert ms.n_vertices == read_mesh(tmp_path / "e.off").n_vertices == np.unique(mesh.vertices, axis=0).shape[0]
    assert ms.uv is None and stl.data[1].shape == (mesh.n_faces, 3)
    (off,) = viewer.open(str(tmp_path / "e.off"), plugin="napari-tissue-cartography")
    assert np.allclose(off.data[0], mesh.vertices, atol=1e-9)
