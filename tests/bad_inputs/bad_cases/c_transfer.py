"""Transfer (transfer_uv, propagate_uv, rigid_align, transfer_qc, qc_table, plot_qc)."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, finite, ntc, sheet, sphere, sphere_plain, tetra


@case("transfer", raises=(InputError, r"(reference|uv)"))
def transfer_reference_without_uv():
    ntc.transfer_uv(tetra(), tetra())


@case("transfer", raises=(InputError, r"method"))
def transfer_method_unknown():
    ntc.transfer_uv(sphere(), sphere_plain(), method="teleport")


@case("transfer", raises=(InputError, r"icp_samples"))
def transfer_icp_samples_zero():
    ntc.transfer_uv(sphere(), sphere_plain(), icp_samples=0)


@case("transfer", raises=(InputError, r"n_iter"))
def transfer_n_iter_negative():
    ntc.transfer_uv(sphere(), sphere_plain(), n_iter=-1)


@case("transfer", raises=(InputError, r"lamb"))
def transfer_lamb_nan():
    ntc.transfer_uv(sphere(), sphere_plain(), lamb=float("nan"))


@case("transfer", raises=(InputError, r"max_rigid_distance"))
def transfer_max_rigid_distance_negative():
    ntc.transfer_uv(sphere(), sphere_plain(), max_rigid_distance=-1.0)


@case("transfer", ok=True)
def transfer_onto_itself_keeps_uv():
    ref = sphere()
    out = ntc.transfer_uv(ref, ntc.Mesh(ref.vertices, ref.faces))
    assert out.has_uv and finite(out.uv)


@case("transfer", ok=True)
def transfer_shifted_target():
    ref = sphere()
    out = ntc.transfer_uv(ref, ntc.Mesh(ref.vertices + 3.0, ref.faces))
    assert out.has_uv and np.allclose(out.vertices, ref.vertices + 3.0)


@case("transfer", raises=(InputError, r"n_samples"))
def rigid_align_n_samples_zero():
    ntc.rigid_align(sphere(), sphere_plain(), n_samples=0)


@case("transfer", raises=(InputError, r"max_iterations"))
def rigid_align_max_iterations_negative():
    ntc.rigid_align(sphere(), sphere_plain(), max_iterations=-1)


@case("transfer", raises=(InputError, r"tolerance"))
def rigid_align_tolerance_nan():
    ntc.rigid_align(sphere(), sphere_plain(), tolerance=float("nan"))


@case("transfer", raises=(InputError, r"key_frame_index"))
def propagate_key_frame_out_of_range():
    ntc.propagate_uv(sphere(), 5, [sphere_plain(), sphere_plain()])


@case("transfer", raises=(InputError, r"frames"))
def propagate_no_frames():
    ntc.propagate_uv(sphere(), 0, [])


@case("transfer", raises=(InputError, r"direction"))
def propagate_direction_unknown():
    ntc.propagate_uv(sphere(), 0, [sphere_plain()], direction="sideways")


@case("transfer", raises=(InputError, r"frames"))
def propagate_frame_not_a_mesh():
    ntc.propagate_uv(sphere(), 0, [sphere_plain(), "frame.obj"])


@case("transfer", raises=(InputError, r"(transferred|uv)"))
def transfer_qc_without_uv():
    ntc.transfer_qc(tetra(), tetra(), sphere())


@case("transfer", raises=(InputError, r"thresholds"))
def transfer_qc_unknown_threshold():
    ref = sphere()
    ntc.transfer_qc(ref, ntc.Mesh(ref.vertices, ref.faces), ref, thresholds={"bogus": 1})


@case("transfer", ok=True)
def qc_table_empty_rows():
    t = ntc.qc_table([])
    assert len(t) == 0


@case("transfer", raises=(InputError, r"rows"))
def qc_table_rows_not_dicts():
    ntc.qc_table([1, 2, 3])


@case("transfer", raises=(InputError, r"table"))
def plot_qc_empty_table(tmp):
    ntc.plot_qc(ntc.qc_table([]), tmp / "qc.svg")


@case("transfer", ok=True)
def transfer_open_sheet():
    ref = sheet(6)
    tgt = ntc.Mesh(ref.vertices + [0.5, 0.0, 0.0], ref.faces)
    out = ntc.transfer_uv(ref, tgt)
    assert out.has_uv and finite(out.uv)


# --- transfer_with_report ---

@case("transfer", raises=(InputError, r"reference: the mesh has no UV map"))
def transfer_with_report_reference_without_uv():
    ntc.transfer_with_report(sphere_plain(), sphere_plain())


@case("transfer", raises=(InputError, r"method"))
def transfer_with_report_method_unknown():
    ntc.transfer_with_report(sphere(), sphere_plain(), method="teleport")


@case("transfer", raises=(InputError, r"n_smooth"))
def transfer_with_report_n_smooth_negative():
    ntc.transfer_with_report(sphere(), sphere_plain(), n_smooth=-1)


@case("transfer", raises=(InputError, r"target"))
def transfer_with_report_target_without_faces():
    ref = sphere()
    ntc.transfer_with_report(ref, ntc.Mesh(ref.vertices, np.zeros((0, 3), int)))


@case("transfer", raises=(InputError, r"target"))
def transfer_with_report_target_not_a_mesh():
    ntc.transfer_with_report(sphere(), np.zeros((10, 3)))


@case("transfer", raises=(InputError, r"max_rigid_distance"))
def transfer_with_report_max_rigid_distance_negative():
    ntc.transfer_with_report(sphere(), sphere_plain(), max_rigid_distance=-1.0)


@case("transfer", ok=True)
def transfer_with_report_translated_frame():
    # frames far apart are aligned by the rigid step first (the report says by how much)
    ref = sphere()
    m, rep = ntc.transfer_with_report(ref, ntc.Mesh(ref.vertices + 1000.0, ref.faces), scale=False)
    assert np.allclose(rep["rigid_matrix"][:3, 3], 1000.0, atol=0.5), rep["rigid_matrix"]
    assert np.abs(m.vertices - (ref.vertices + 1000.0)).max() < 0.5


@case("transfer", ok=True)
def transfer_with_report_identity():
    ref = sphere()
    m, rep = ntc.transfer_with_report(ref, ntc.Mesh(ref.vertices, ref.faces))
    assert rep["inverted_remaining"] == 0 and abs(rep["rigid_scale"] - 1) < 1e-3, rep
    assert np.abs(m.vertices - ref.vertices).max() < 0.5
    assert m.uv is not None


@case("transfer", ok=True, timeout=40)
def propagate_long_chain_no_folds():
    # a 10-frame chain of an ellipsoid stretching step by step, each frame meshed on its own:
    # the map must reach the last frame without inverted (folded) triangles
    ref = sphere(r=8.0, n_lat=10, n_lon=20)
    frames = []
    for k in range(10):
        a = 8.0 * (1 + 0.04 * k)
        m = ntc.datasets.ellipsoid_mesh((20.0, 20.0, 20.0), (a, 8.0, 8.0 / (1 + 0.02 * k)), 12, 24)
        frames.append(ntc.Mesh(m.vertices, m.faces))
    meshes, table = ntc.propagate_uv(ref, 0, frames)
    assert all(m is not None for m in meshes), table[["frame", "ok", "reason"]]
    assert int(table["inverted"].max()) == 0, table["inverted"].tolist()
    assert bool(table["ok"].all()), table[["frame", "reason"]]


# --- method="affine", landmarks=, the sliding QC, transfer_to_each ---

def _lm(ref, idx=(0, 15, 40, 77, 120)):
    p = ref.vertices[list(idx)]
    return p, p + 0.5


@case("transfer", ok=True)
def transfer_affine_onto_stretched_sphere():
    ref = sphere()
    c = ref.vertices.mean(0)
    tgt = ntc.Mesh((ref.vertices - c) * [1.3, 1.0, 0.85] + c, ref.faces)
    m, rep = ntc.transfer_with_report(ref, tgt, method="affine")
    assert rep["affine_det"] > 0 and rep["inverted_remaining"] == 0
    assert np.abs(m.vertices - tgt.vertices).max() < 0.5


@case("transfer", raises=(InputError, r"landmarks: expected a pair"))
def transfer_landmarks_not_a_pair():
    ref = sphere()
    ntc.transfer_uv(ref, sphere_plain(), method="affine", landmarks=ref.vertices[:4])


@case("transfer", raises=(InputError, r"landmarks: .*\(K, 3\)"))
def transfer_landmarks_2d():
    ref = sphere()
    ntc.transfer_uv(ref, sphere_plain(), landmarks=(ref.vertices[:4, :2], ref.vertices[:4, :2]))


@case("transfer", raises=(InputError, r"landmarks: expected at least 3 pairs"))
def transfer_landmarks_two_pairs():
    ref = sphere()
    ntc.transfer_uv(ref, sphere_plain(), method="rigid", landmarks=(ref.vertices[:2], ref.vertices[:2]))


@case("transfer", raises=(InputError, r"landmarks: .*NaN"))
def transfer_landmarks_nan():
    ref = sphere()
    a, b = _lm(ref)
    b = b.copy()
    b[1, 2] = np.nan
    ntc.transfer_uv(ref, sphere_plain(), method="conformal", landmarks=(a, b))


@case("transfer", raises=(InputError, r"landmarks: the target points are collinear"))
def transfer_landmarks_collinear():
    ref = sphere()
    a, _ = _lm(ref)
    line = np.outer(np.arange(5.0), [1.0, 2.0, 3.0])
    ntc.transfer_uv(ref, sphere_plain(), landmarks=(a, line))


@case("transfer", raises=(InputError, r"landmarks: 5 reference points but 4"))
def transfer_landmarks_mismatched():
    ref = sphere()
    a, b = _lm(ref)
    ntc.transfer_uv(ref, sphere_plain(), method="affine", landmarks=(a, b[:4]))


@case("transfer", raises=(InputError, r"landmark_weight"))
def transfer_landmark_weight_negative():
    ntc.transfer_uv(sphere(), sphere_plain(), landmark_weight=-1.0)


@case("transfer", ok=True)
def transfer_landmarks_every_method():
    ref = sphere()
    tgt = ntc.Mesh(ref.vertices + 2.0, ref.faces)
    a = ref.vertices[[0, 15, 40, 77, 120]]
    for method in ("rigid", "shrinkwrap", "conformal", "affine"):
        m = ntc.transfer_uv(ref, tgt, method=method, landmarks=(a, a + 2.0))
        assert np.abs(m.vertices - tgt.vertices).max() < 0.5, method


@case("transfer", raises=(InputError, r"prediction"))
def transfer_qc_prediction_wrong_shape():
    ref = sphere()
    ntc.transfer_qc(ref, ref, ref, prediction=np.zeros((4, 3)))


@case("transfer", raises=(InputError, r"landmarks"))
def transfer_qc_landmarks_one_side():
    ref = sphere()
    ntc.transfer_qc(ref, ref, ref, landmarks=(ref.vertices[:4],))


@case("transfer", raises=(InputError, r"landmarks: expected one entry per frame"))
def propagate_landmarks_wrong_count():
    ref = sphere()
    ntc.propagate_uv(ref, 0, [sphere_plain(), sphere_plain()], landmarks=[ref.vertices[:4]])


@case("transfer", raises=(InputError, r"targets"))
def transfer_to_each_no_targets():
    from napari_tissue_cartography.transfer import transfer_to_each

    transfer_to_each(sphere(), [])


@case("transfer", raises=(InputError, r"landmarks\[0\]"))
def transfer_to_each_landmarks_bad_shape():
    from napari_tissue_cartography.transfer import transfer_to_each

    ref = sphere()
    transfer_to_each(ref, [sphere_plain()], reference_landmarks=ref.vertices[:4],
                     landmarks=[np.zeros((4, 2))])


@case("transfer", raises=(InputError, r"target"))
def predict_positions_target_not_a_mesh():
    from napari_tissue_cartography.transfer import predict_positions

    predict_positions(sphere(), "target.obj")


# -- found in review (wip-rev-api): landmarks in another unit overflowed the alignment ------------

@case("transfer", raises=(InputError, r"landmarks: reference point 0 .* lies far outside the reference mesh"))
def transfer_landmarks_far_outside_the_mesh():
    # was IndexError (cKDTree index past the end) inside the rigid ICP
    ref = sphere()
    idx = [0, 10, 20, 30]
    ntc.transfer_uv(ref, sphere_plain(), method="affine", landmarks=(ref.vertices[idx] * 1e300, ref.vertices[idx]))


@case("transfer", raises=(InputError, r"landmarks: target point 0 .* lies far outside the target mesh"))
def transfer_qc_landmarks_far_outside_the_mesh():
    # was a silent result: landmark_error_mean inf, sliding not assessed (the prediction's SVD failed)
    ref = sphere()
    idx = [0, 10, 20, 30]
    ntc.transfer_qc(ref, sphere_plain(), ref, landmarks=(ref.vertices[idx], ref.vertices[idx] * 1e200))
