"""Transfer QC (transfer/qc.py): transfer_qc, qc_table, plot_qc; the one flip and distortion
definition."""

from __future__ import annotations

import numpy as np
import pytest
import xml.etree.ElementTree as ET

from _transfer_cases import *  # noqa: F401,F403 -- the shared surfaces and fixtures
from _transfer_cases import _movie, _read, _rot  # noqa: F401
from _transfer_cases import old_distortion, old_inverted_faces, old_mean_edge, old_rotvec, old_similarity  # noqa: F401
from _transfer_cases import folded, old_uniform_laplacian  # noqa: F401
from napari_tissue_cartography import transfer as T
from napari_tissue_cartography.errors import ComputationError, InputError
from napari_tissue_cartography.types import Mesh

# ----------------------------------------------------------------------------------------
# QC
# ----------------------------------------------------------------------------------------
def test_qc_identity_and_flags(sphere_case, tmp_path):
    ref, _, _ = sphere_case
    qc = T.transfer_qc(ref, ref, ref)
    assert qc["mean_distance"] < 1e-9 and qc["hausdorff"] < 1e-9
    assert qc["inverted"] == 0 and not qc["mirror"]
    assert qc["conformal_max"] == pytest.approx(1.0, abs=1e-6)
    assert qc["area_log_std"] < 1e-9 and qc["angle_error_deg"] < 1e-6
    assert qc["ok"] and qc["reason"] == ""
    # a mirrored copy (same faces): flagged as a mirror flip
    mir = ref.copy(vertices=ref.vertices * [1, 1, -1])
    q2 = T.transfer_qc(mir, Mesh(mir.vertices, mir.faces), ref)
    assert q2["mirror"] and not q2["ok"] and "mirror" in q2["reason"]
    # far from the target: distance flagged (0.1 × edge length default)
    off = ref.copy(vertices=ref.vertices * 1.05)
    q3 = T.transfer_qc(off, ref, ref)
    assert not q3["ok"] and "distance" in q3["reason"]
    assert q3["mean_distance"] == pytest.approx(np.mean(np.linalg.norm(ref.vertices, axis=1)) * 0.05, rel=0.2)
    # stretched: area ratio and conformal distortion seen
    st = ref.copy(vertices=ref.vertices * [1.5, 1, 1])
    q4 = T.transfer_qc(st, Mesh(st.vertices, st.faces), ref)
    assert q4["conformal_max"] > 1.3 and q4["area_log_std"] > 0.05
    with pytest.raises(InputError, match="faces"):
        T.transfer_qc(Mesh(ref.vertices[:3], [[0, 1, 2]]), ref, ref)
    tab = T.qc_table([dict(qc, frame=1), dict(q3, frame=0)])
    assert list(tab["frame"]) == [0, 1] and list(tab.columns[:3]) == ["frame", "ok", "reason"]
    p = T.plot_qc(tab, tmp_path / "qc.svg")
    root = ET.parse(p).getroot()
    assert root.tag.endswith("svg")
    # matplotlib's SVG: one group per curve (6 series over the 3 panels) ...
    ids = [e.get("id", "") for e in root.iter() if e.tag.endswith("g")]
    assert len([i for i in ids if i.startswith("qc-line-")]) == 6
    # ... and the failing frame is shaded: one shading per panel
    assert sorted(i for i in ids if i.startswith("qc-fail-")) == ["qc-fail-0-0", "qc-fail-1-0", "qc-fail-2-0"]
    png = T.plot_qc(tab, tmp_path / "qc.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert T.plot_qc(tab, tmp_path / "qc.pdf").read_bytes()[:4] == b"%PDF"
    with pytest.raises(InputError, match="path"):
        T.plot_qc(tab, tmp_path / "qc.gif")
    with pytest.raises(InputError, match="does not exist"):
        T.plot_qc(tab, tmp_path / "nowhere" / "qc.svg")


# ----------------------------------------------------------------------------------------
# one definition: the QC's distortion and flips are _geometry's
# ----------------------------------------------------------------------------------------
def test_qc_flip_count_is_orientation_flips(sphere_case):
    from napari_tissue_cartography._geometry import face_areas, face_normals, orientation_flips

    ref, tgt, _ = sphere_case
    out = T.transfer_uv(ref, tgt, "shrinkwrap")
    x_fold, _, _ = folded(out, vertex=100, push=2.5)
    for x in (out.vertices, x_fold):
        moved = out.copy(vertices=x)
        qc = T.transfer_qc(moved, tgt, ref)
        # directly: the face normal against the target normal under it (the sum of the target
        # face normals closest to its corners), majority weighted by the reference face areas
        d2, I, _ = igl_closest(x, tgt)
        tfn = face_normals(tgt.vertices, tgt.faces)
        s = np.einsum("fi,fi->f", face_normals(x, ref.faces), tfn[I][ref.faces].sum(1))
        direct = orientation_flips(s, face_areas(ref.vertices, ref.faces))
        assert qc["inverted"] == int(direct["flipped"].sum())
        assert qc["degenerate"] == int(direct["degenerate"].sum())
    assert T.transfer_qc(out, tgt, ref)["inverted"] == 0
    assert qc["inverted"] > 0 and not qc["ok"] and "inverted" in qc["reason"]
    # the fold seen by the old hand-written test too (it counted degenerate faces as inverted)
    surf = T._target._Surface(tgt.vertices, tgt.faces)
    bad_old, _ = old_inverted_faces(x_fold, ref.faces, surf, surf.closest(x_fold)[1])
    assert qc["inverted"] + qc["degenerate"] == int(bad_old.sum())


def igl_closest(x, mesh):
    import igl

    return igl.point_mesh_squared_distance(x, mesh.vertices, mesh.faces)


def test_qc_distortion_matches_the_original(sphere_case):
    from napari_tissue_cartography._geometry import map_distortion

    ref, tgt, _ = sphere_case
    out = T.transfer_uv(ref, tgt, "shrinkwrap")
    for x in (out.vertices, ref.vertices * [1.5, 1, 1], folded(out, 100)[0]):
        K_old, ratio_old = old_distortion(ref.vertices, x, ref.faces)
        d = map_distortion(ref.vertices, ref.faces, x)
        np.testing.assert_allclose(d["conformal"], K_old, rtol=1e-6)
        np.testing.assert_allclose(d["area_ratio"], ratio_old, rtol=1e-9)
        qc = T.transfer_qc(out.copy(vertices=x), Mesh(x, ref.faces), ref)
        Kf = K_old[np.isfinite(K_old)]
        assert qc["conformal_p99"] == pytest.approx(np.percentile(Kf, 99), rel=1e-6)
        assert qc["area_log_std"] == pytest.approx(np.log(ratio_old[ratio_old > 0]).std(), rel=1e-6)


def test_mean_edge_is_igl_and_matches_the_original(sphere_case, tube_case):
    from napari_tissue_cartography._geometry import unique_edges

    ref, tgt, _ = sphere_case
    tref, _, _ = tube_case
    for m in (ref, tgt):  # closed: every edge is two half-edges, the old mean exactly
        assert T._target._mean_edge(m.vertices, m.faces) == pytest.approx(old_mean_edge(m.vertices, m.faces), rel=1e-12)
    # with a boundary libigl counts each edge once (the old half-edge mean gave boundary edges
    # half the weight of interior ones): the unique-edge mean, within 0.5 % of the old one
    e = unique_edges(tref.faces, tref.n_vertices)
    h = T._target._mean_edge(tref.vertices, tref.faces)
    assert h == pytest.approx(np.linalg.norm(tref.vertices[e[:, 0]] - tref.vertices[e[:, 1]], axis=1).mean(), rel=1e-12)
    assert h == pytest.approx(old_mean_edge(tref.vertices, tref.faces), rel=5e-3)
    assert T.transfer_qc(ref, ref, ref)["edge_length"] == pytest.approx(old_mean_edge(ref.vertices, ref.faces))
