"""Batch (batch_project, iter_batch_projection, transfer_meshes): argument checks."""

from __future__ import annotations

import numpy as np

from _harness import case, unchanged

from ._common import InputError, InputFileNotFoundError, OutputExistsError, ball_volume, ntc, sphere


def _vm():
    return ball_volume(24, 9.0), sphere(r=5.0, center=(11.5, 11.5, 11.5))


@case("batch", raises=(InputError, r"volumes"))
def batch_no_volumes():
    ntc.batch_project([], reference=sphere(), size=8)


@case("batch", raises=(InputError, r"volumes: the pattern .*nothing\*\.tif.* match"))
def batch_glob_matches_nothing(tmp):
    ntc.batch_project(str(tmp / "nothing*.tif"), reference=sphere(), size=8)


@case("batch", raises=(InputError, r"key_frame"))
def batch_key_frame_out_of_range():
    v, m = _vm()
    ntc.batch_project([v, v], meshes=[m, m], reference=m, key_frame=7, size=8)


@case("batch", raises=(InputError, r"size"))
def batch_size_huge():
    v, m = _vm()
    ntc.batch_project([v], meshes=[m], size=10**6)


@case("batch", raises=(InputError, r"size"))
def batch_size_zero():
    v, m = _vm()
    ntc.batch_project([v], meshes=[m], size=0)


@case("batch", raises=(InputError, r"offsets"))
def batch_offsets_nan():
    v, m = _vm()
    ntc.batch_project([v], meshes=[m], size=8, offsets=(np.nan,))


@case("batch", raises=(InputError, r"grid"))
def batch_grid_unknown():
    v, m = _vm()
    ntc.batch_project([v], meshes=[m], size=8, grid="hex")


@case("batch", raises=(InputError, r"method"))
def batch_method_unknown():
    v, m = _vm()
    ntc.batch_project([v, v], meshes=[m, m], reference=m, size=8, method="teleport")


@case("batch", raises=(InputError, r"meshes"))
def batch_meshes_count_mismatch():
    v, m = _vm()
    ntc.batch_project([v, v, v], meshes=[m, m], size=8)


@case("batch", raises=(InputError, r"direction"))
def batch_direction_unknown():
    v, m = _vm()
    ntc.batch_project([v, v], meshes=[m, m], reference=m, size=8, direction="up")


@case("batch", raises=(InputError, r"(meshes|recipe|reference)"))
def batch_no_mesh_source():
    v, _ = _vm()
    ntc.batch_project([v], size=8)


@case("batch", raises=(InputError, r"recipe"))
def batch_recipe_not_a_dict():
    v, _ = _vm()
    ntc.batch_project([v], recipe=[1, 2], size=8)


@case("batch", raises=(InputError, r"recipe: expected a MeshRecipe, a dict or a callable"))
def batch_recipe_path_not_supported(tmp):
    v, _ = _vm()
    ntc.batch_project([v], recipe=tmp / "recipe.json", size=8)


@case("batch", raises=(InputError, r"recipe"))
def batch_recipe_unknown_step():
    v, _ = _vm()
    ntc.batch_project([v], recipe={"explode": {}}, size=8)


@case("batch", raises=(InputError, r"out_dir"))
def batch_out_dir_is_a_file(tmp):
    v, m = _vm()
    (tmp / "out").write_text("a file")
    with unchanged(tmp):
        ntc.batch_project([v], meshes=[m], size=8, out_dir=tmp / "out")


@case("batch", raises=(InputError, r"out_dir: .* already holds outputs .*overwrite=True"))
def batch_existing_outputs_kept(tmp):
    v, m = _vm()
    ntc.batch_project([v], meshes=[m], size=8, out_dir=tmp / "out")
    with unchanged(tmp):
        ntc.batch_project([v], meshes=[m], size=8, out_dir=tmp / "out")


@case("batch", ok=True)
def batch_one_frame_in_memory():
    v, m = _vm()
    r = ntc.batch_project([v], meshes=[m], size=8)
    assert r is not None


@case("batch", raises=(InputError, r"targets"))
def transfer_meshes_no_targets():
    ntc.transfer_meshes(sphere(), [])


@case("batch", raises=(InputError, r"mode"))
def transfer_meshes_mode_unknown():
    ntc.transfer_meshes(sphere(), [sphere()], mode="sideways")


@case("batch", raises=(InputError, r"key_frame"))
def transfer_meshes_key_frame_out_of_range():
    ntc.transfer_meshes(sphere(), [sphere()], key_frame=4)


@case("batch", raises=(InputFileNotFoundError, r"ref\.obj"))
def transfer_meshes_reference_missing(tmp):
    ntc.transfer_meshes(tmp / "ref.obj", [sphere()])
