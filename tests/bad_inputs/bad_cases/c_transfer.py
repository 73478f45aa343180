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
