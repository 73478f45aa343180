"""Cross-sample alignment: method="affine", landmarks=, and the QC that sees tangential sliding.

The case of issue 15: a reference stretched by diag(1.3, 1, 0.85), rotated, shifted and
re-meshed (an icosphere instead of a latitude-longitude mesh) must map with a mean
correspondence error ≤ 3 µm on a 60 µm ellipsoid and no flipped triangle; the similarity
(rigid with scale, then shrink-wrap) slides the map and must do worse, and the QC must say so.
"""

from __future__ import annotations

import numpy as np
import pytest

from _transfer_cases import _rot, bumped, trimesh, uv_sphere_ref

import napari_tissue_cartography as ntc
from napari_tissue_cartography.datasets import ellipsoid_mesh
from napari_tissue_cartography.errors import InputError
from napari_tissue_cartography.transfer import predict_positions, transfer_qc
from napari_tissue_cartography.transfer._affine import _guard
from napari_tissue_cartography.transfer._target import _Surface

STRETCH = np.diag([1.3, 1.0, 0.85])
R1 = _rot([0.3, -0.5, 0.8])
T1 = np.array([10.0, -6.0, 4.0])


def _affine(v):
    return v @ (R1 @ STRETCH).T + T1


@pytest.fixture(scope="module")
def stretched_case():
    ref = uv_sphere_ref()  # 60 x 40 x 30 µm ellipsoid with one bump (no symmetry)
    ico = trimesh.creation.icosphere(4)
    tgt = ntc.Mesh(_affine(bumped(np.asarray(ico.vertices))), np.asarray(ico.faces))
    return ref, tgt, _affine(ref.vertices)


def _err(mesh, truth):
    return np.linalg.norm(mesh.vertices - truth, axis=1)


def test_affine_maps_a_stretched_remeshed_reference(stretched_case):
    ref, tgt, truth = stretched_case
    assert np.ptp(ref.vertices, axis=0).max() == pytest.approx(60.0, abs=0.1)
    out, rep = ntc.transfer_with_report(ref, tgt, method="affine")
    e = _err(out, truth)
    assert e.mean() <= 3.0 and e.mean() < 1.0  # measured 0.70 µm
    assert rep["inverted_remaining"] == 0 and rep["affine_det"] > 0
    # the affine part recovered the anisotropy: singular values 1.3, 1, 0.85
    sv = np.linalg.svd(rep["affine_matrix"][:3, :3], compute_uv=False)
    np.testing.assert_allclose(sv, [1.3, 1.0, 0.85], atol=0.02)
    assert rep["affine_condition"] == pytest.approx(1.3 / 0.85, abs=0.03)
    q = transfer_qc(out, tgt, ref)
    assert q["inverted"] == 0 and q["ok"], q["reason"]
    assert q["sliding_mean"] < 0.1 * q["edge_length"] and q["distortion_change"] < 0.02


@pytest.mark.parametrize("method", ["shrinkwrap", "rigid"])
def test_similarity_slides_and_the_qc_sees_it(stretched_case, method):
    ref, tgt, truth = stretched_case
    out = ntc.transfer_uv(ref, tgt, method=method)
    e = _err(out, truth)
    assert e.mean() > 3.0  # measured 3.3 (shrinkwrap) and 3.9 µm (rigid)
    q = transfer_qc(out, tgt, ref)
    assert not q["ok"] and "sliding" in q["reason"]
    # the sliding figure is the correspondence error (the affine prediction is the truth here)
    assert q["sliding_mean"] == pytest.approx(e.mean(), rel=0.15)
    if method == "shrinkwrap":
        # on the surface, no fold: the closest-point checks alone pass this frame
        assert q["mean_distance"] < 0.1 * q["edge_length"] and q["hausdorff"] < q["edge_length"]
        assert q["inverted"] == 0
        assert q["reason"].startswith("sliding")


def test_tangential_slide_fails_the_qc_a_correct_transfer_passes():
    ref = uv_sphere_ref()
    surf = _Surface(ref.vertices, ref.faces)
    good = transfer_qc(ref, ref, ref)
    assert good["ok"] and good["sliding_mean"] < 1e-6
    # slide the correspondence along the surface: rotate about the long axis, project back
    slid = surf.closest(ref.vertices @ _rot([0.3, 0, 0]).T)[2]
    q = transfer_qc(ref.copy(vertices=slid), ref, ref)
    h = q["edge_length"]
    assert q["mean_distance"] < 0.1 * h and q["hausdorff"] < h and q["inverted"] == 0  # distances pass
    assert q["sliding_mean"] > 2 * h and not q["ok"] and "sliding" in q["reason"]
    # prediction=None: not assessed (NaN), and the slide passes, as before this check existed
    q0 = transfer_qc(ref.copy(vertices=slid), ref, ref, prediction=None)
    assert q0["ok"] and not q0["sliding_assessed"] and np.isnan(q0["sliding_mean"])
    # the threshold is honoured in µm
    q1 = transfer_qc(ref.copy(vertices=slid), ref, ref, thresholds={"max_sliding_um": 100.0})
    assert q1["ok"], q1["reason"]


# turned by 2.6 rad about (nearly) the long axis: the symmetric copy turned by π less is nearer
# the identity, which the rigid step prefers among equally good fits
R2 = _rot([2.6, 0.2, 0.1])


def _affine2(v):
    return v @ (R2 @ STRETCH).T + T1


def _plain_case():
    ref = ellipsoid_mesh((0, 0, 0), (30.0, 20.0, 15.0), 40, 80)  # symmetric: 4 proper self-maps
    ico = trimesh.creation.icosphere(4)
    tgt = ntc.Mesh(_affine2(np.asarray(ico.vertices) * [30.0, 20.0, 15.0]), np.asarray(ico.faces))
    idx = [0, 400, 1500, 2500, 3000]
    lm_ref = ref.vertices[idx]
    return ref, tgt, (lm_ref, _affine2(lm_ref))


def test_landmarks_pick_the_right_one_of_symmetric_solutions():
    ref, tgt, lm = _plain_case()
    truth = _affine2(ref.vertices)
    without = _err(ntc.transfer_uv(ref, tgt, method="affine"), truth).mean()
    out, rep = ntc.transfer_with_report(ref, tgt, method="affine", landmarks=lm)
    e = _err(out, truth)
    assert without > 20.0  # the inertia frames choose a symmetric copy: the test can fail
    assert e.mean() <= 3.0 and rep["inverted_remaining"] == 0 and rep["landmarks"] == 5
    q = transfer_qc(out, tgt, ref, landmarks=lm)
    assert q["ok"], q["reason"]
    assert q["landmark_error_mean"] < 1.0
    # the QC with landmarks fails the symmetric copy
    q_bad = transfer_qc(ntc.transfer_uv(ref, tgt, method="affine"), tgt, ref, landmarks=lm)
    assert not q_bad["ok"] and "landmarks" in q_bad["reason"] and q_bad["landmark_error_mean"] > 20
    # every method takes landmarks (the rigid step starts from their Procrustes fit)
    for method in ("rigid", "shrinkwrap"):
        assert _err(ntc.transfer_uv(ref, tgt, method=method, landmarks=lm), truth).mean() < 10.0


def test_predict_positions_is_the_affine_truth(stretched_case):
    ref, tgt, truth = stretched_case
    p = predict_positions(ref, tgt)
    assert np.linalg.norm(p - truth, axis=1).mean() < 1.0


def test_affine_guard():
    assert _guard(np.diag([1.0, 1.0, -1.0])) is None  # a reflection is never returned
    G = _guard(np.diag([10.0, 1.0, 0.01]))
    s = np.linalg.svd(G, compute_uv=False)
    assert s[0] / s[2] == pytest.approx(6.0) and np.linalg.det(G) > 0
    np.testing.assert_allclose(_guard(np.diag([1.3, 1.0, 0.85])), np.diag([1.3, 1.0, 0.85]))


@pytest.mark.parametrize(
    "landmarks, match",
    [
        (np.zeros((4, 3)), "pair"),
        ((np.zeros((4, 3)),), "pair"),
        ((np.zeros((4, 2)), np.zeros((4, 2))), r"\(K, 3\)"),
        ((np.eye(3)[:2], np.eye(3)[:2]), "at least 3"),
        ((np.eye(3), np.eye(4)[:, :3]), "same number"),
        ((np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2.0]]), np.eye(3)), "collinear"),
        ((np.eye(3), np.full((3, 3), np.nan)), "NaN"),
        ((np.eye(3), [["a", "b", "c"]] * 3), "not numbers"),
    ],
)
def test_bad_landmarks_named(stretched_case, landmarks, match):
    ref, tgt, _ = stretched_case
    with pytest.raises(InputError, match=match) as exc:
        ntc.transfer_uv(ref, tgt, method="affine", landmarks=landmarks)
    assert "landmarks" in str(exc.value)
    with pytest.raises(InputError, match="landmarks"):
        transfer_qc(ref, ref, ref, landmarks=landmarks)


def test_bad_prediction_and_weight_named(stretched_case):
    ref, tgt, _ = stretched_case
    with pytest.raises(InputError, match="prediction"):
        transfer_qc(ref, ref, ref, prediction=np.zeros((3, 3)))
    with pytest.raises(InputError, match="prediction"):
        transfer_qc(ref, ref, ref, prediction="similarity")
    with pytest.raises(InputError, match="landmark_weight"):
        ntc.transfer_uv(ref, tgt, landmark_weight=0)


def test_propagate_with_landmarks_per_frame():
    ref, tgt, lm = _plain_case()
    meshes, table = ntc.propagate_uv(ref, 0, [ref, tgt], "affine", landmarks=[lm[0], lm[1]])
    assert bool(table["ok"].all()), table["reason"].tolist()
    assert _err(meshes[1], _affine2(ref.vertices)).mean() <= 3.0
    assert table.loc[1, "landmark_error_mean"] < 1.0 and table.loc[1, "sliding_mean"] < 0.5
    with pytest.raises(InputError, match="one entry per frame"):
        ntc.propagate_uv(ref, 0, [ref, tgt], "affine", landmarks=[lm[0]])
    with pytest.raises(InputError, match="different numbers"):
        ntc.propagate_uv(ref, 0, [ref, tgt], "affine", landmarks=[lm[0], lm[1][:4]])


def test_affine_overlap_is_judged_after_the_affine_fit():
    """A target of other proportions (sheared, stretched 1.6 / 1 / 0.7) is farther than the
    overlap limit from its best similarity: method="affine" must not refuse it for that, while
    the similarity methods still do."""
    ref = uv_sphere_ref()
    A = np.array([[1.6, 0.3, 0.0], [0.0, 1.0, 0.2], [0.0, 0.0, 0.7]])
    tgt = ntc.Mesh(ref.vertices @ A.T + T1, ref.faces)
    idx = np.linspace(0, len(ref.vertices) - 1, 6).astype(int)
    lm = (ref.vertices[idx], ref.vertices[idx] @ A.T + T1)
    with pytest.raises(InputError, match="after rigid alignment"):
        ntc.transfer_uv(ref, tgt, method="shrinkwrap", landmarks=lm)
    out, rep = ntc.transfer_with_report(ref, tgt, method="affine", landmarks=lm)
    e = _err(out, ref.vertices @ A.T + T1)
    assert e.mean() <= 3.0 and rep["inverted_remaining"] == 0
