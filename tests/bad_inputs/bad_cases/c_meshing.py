"""Meshing (marching_cubes, mesh_thin_shell): level, step, σ, masks and empty data."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, ball_volume, finite, ntc



def _shell():
    return (ball_volume(16, 6.5)[0] > 0.5) & ~(ball_volume(16, 4.5)[0] > 0.5)


def _vol():
    return ball_volume(16, 5.0)


@case("meshing", raises=(InputError, r"step_size"))
def mc_step_larger_than_volume():
    ntc.marching_cubes(_vol(), level=0.5, step_size=10**6)


@case("meshing", raises=(InputError, r"step_size"))
def mc_step_zero():
    ntc.marching_cubes(_vol(), level=0.5, step_size=0)


@case("meshing", raises=(InputError, r"step_size"))
def mc_step_negative():
    ntc.marching_cubes(_vol(), level=0.5, step_size=-1)


@case("meshing", raises=(InputError, r"step_size"))
def mc_step_float():
    ntc.marching_cubes(_vol(), level=0.5, step_size=1.5)


@case("meshing", raises=(InputError, r"smooth_sigma"))
def mc_smooth_sigma_huge():
    ntc.marching_cubes(_vol(), level=0.5, smooth_sigma=1e9)


@case("meshing", raises=(InputError, r"smooth_sigma"))
def mc_smooth_sigma_negative():
    ntc.marching_cubes(_vol(), level=0.5, smooth_sigma=-1.0)


@case("meshing", raises=(InputError, r"level"))
def mc_level_above_max():
    ntc.marching_cubes(_vol(), level=5.0)


@case("meshing", raises=(InputError, r"level"))
def mc_level_nan():
    ntc.marching_cubes(_vol(), level=float("nan"))


@case("meshing", raises=(InputError, r"level"))
def mc_level_string():
    ntc.marching_cubes(_vol(), level="half")


@case("meshing", raises=(InputError, r"(volume|data).*(empty|size|zero)"))
def mc_empty_volume():
    ntc.marching_cubes(np.zeros((1, 0, 4, 4), np.float32), level=0.5)


@case("meshing", raises=(InputError, r"(volume|data|mask).*(all|empty|false|no voxel|surface)"))
def mc_all_false_mask_volume():
    ntc.marching_cubes(np.zeros((1, 8, 8, 8), bool))


@case("meshing", raises=(InputError, r"(volume|data|constant|level|surface)"))
def mc_constant_volume():
    ntc.marching_cubes(np.ones((1, 8, 8, 8), np.float32))


@case("meshing", raises=(InputError, r"(volume|data).*(complex)"))
def mc_complex_volume():
    ntc.marching_cubes(_vol().astype(np.complex64), level=0.5)


@case("meshing", raises=(InputError, r"(volume|data).*(NaN|finite)"))
def mc_all_nan():
    v = _vol()
    v[:] = np.nan
    ntc.marching_cubes(v, level=0.5)


@case("meshing", raises=(InputError, r"spacing"))
def mc_spacing_string():
    ntc.marching_cubes(_vol(), level=0.5, spacing="1.0")


@case("meshing", raises=(InputError, r"spacing"))
def mc_spacing_negative():
    ntc.marching_cubes(_vol(), level=0.5, spacing=(1, -1, 1))


@case("meshing", raises=(InputError, r"origin"))
def mc_origin_wrong_length():
    ntc.marching_cubes(_vol(), level=0.5, origin=(0, 0))


@case("meshing", raises=(InputError, r"origin"))
def mc_origin_nan():
    ntc.marching_cubes(_vol(), level=0.5, origin=(0, np.nan, 0))


@case("meshing", raises=(InputError, r"mask"))
def mc_mask_wrong_shape():
    ntc.marching_cubes(_vol(), level=0.5, mask=np.ones((4, 4, 4), bool))


@case("meshing", raises=(InputError, r"mask"))
def mc_mask_all_false():
    ntc.marching_cubes(_vol(), level=0.5, mask=np.zeros((16, 16, 16), bool))


@case("meshing", raises=(InputError, r"inside"))
def mc_inside_unknown():
    ntc.marching_cubes(_vol(), level=0.5, inside="up")


@case("meshing", raises=(InputError, r"channel"))
def mc_channel_out_of_range():
    ntc.marching_cubes(_vol(), level=0.5, channel=2)


@case("meshing", ok=True)
def mc_single_voxel():
    v = np.zeros((1, 5, 5, 5), np.float32)
    v[0, 2, 2, 2] = 1
    m = ntc.marching_cubes(v, level=0.5)
    assert m.n_faces > 0 and np.all(np.isfinite(m.vertices))


@case("meshing", ok=True)
def mc_touching_border_padded():
    v = np.ones((1, 6, 6, 6), np.float32)
    v[0, :, :, 0] = 0
    m = ntc.marching_cubes(v, level=0.5)
    q = ntc.mesh_quality(m)
    assert q["closed"] if "closed" in q else True


@case("meshing", ok=True)
def mc_outward_normals():
    m = ntc.marching_cubes(_vol(), level=0.5)
    c = m.vertices.mean(0)
    n = ntc.vertex_normals(m.vertices, m.faces)
    assert np.mean(np.sum((m.vertices - c) * n, axis=1) > 0) > 0.95


@case("meshing", raises=(InputError, r"closing"))
def thin_shell_closing_larger_than_volume():
    shell = ball_volume(16, 6.0)[0] > 0.5
    shell &= ~(ball_volume(16, 4.0)[0] > 0.5)
    ntc.mesh_thin_shell(shell, closing=1e6)


@case("meshing", raises=(InputError, r"closing"))
def thin_shell_closing_negative():
    shell = ball_volume(16, 6.0)[0] > 0.5
    ntc.mesh_thin_shell(shell, closing=-1.0)


@case("meshing", raises=(InputError, r"(shell_mask|mask).*(empty|all|false|no voxel)"))
def thin_shell_all_false():
    ntc.mesh_thin_shell(np.zeros((8, 8, 8), bool))


@case("meshing", raises=(InputError, r"surface"))
def thin_shell_surface_unknown():
    ntc.mesh_thin_shell(_shell(), surface="inner")


@case("meshing", raises=(InputError, r"method"))
def thin_shell_method_unknown():
    ntc.mesh_thin_shell(_shell(), method="glue")


@case("meshing", raises=(InputError, r"poisson_depth"))
def thin_shell_poisson_depth_huge():
    ntc.mesh_thin_shell(_shell(), method="poisson", poisson_depth=40)


@case("meshing", raises=(InputError, r"(shell_mask|mask).*(shape|dimension)"))
def thin_shell_2d_mask():
    ntc.mesh_thin_shell(np.ones((8, 8), bool))


# --- pipeline.MeshRecipe / mesh_from_volume (the one meshing recipe of GUI, batch and demo) ---

def _recipe(d):
    from napari_tissue_cartography.pipeline import MeshRecipe

    return MeshRecipe.from_dict(d)


@case("meshing", raises=(InputError, r"recipe: unknown keys \['thresh'\]"))
def recipe_unknown_key():
    _recipe({"thresh": 0.5})


@case("meshing", raises=(InputError, r"recipe: expected a dict of MeshRecipe fields, got list"))
def recipe_not_a_dict():
    _recipe([("threshold", 0.5)])


@case("meshing", raises=(InputError, r"method: expected one of"))
def recipe_method_unknown():
    _recipe({"method": "magic"})


@case("meshing", raises=(InputError, r"surface: expected one of"))
def recipe_surface_unknown():
    _recipe({"surface": "shell inner"})


@case("meshing", raises=(InputError, r"sigma: expected a finite µm value >= 0"))
def recipe_sigma_negative():
    _recipe({"sigma": -1.0})


@case("meshing", raises=(InputError, r"threshold: expected 'otsu' or a finite number"))
def recipe_threshold_nan():
    _recipe({"threshold": float("nan")})


@case("meshing", raises=(InputError, r"level: expected a number in \(0, 1\)"))
def recipe_level_one():
    _recipe({"level": 1.0})


@case("meshing", raises=(InputError, r"step_size"))
def recipe_step_size_zero():
    _recipe({"step_size": 0})


@case("meshing", raises=(InputError, r"fill_holes: expected True or False"))
def recipe_bool_as_string():
    _recipe({"fill_holes": "yes"})


@case("meshing", raises=(InputError, r"target_edge_length"))
def recipe_edge_length_negative():
    _recipe({"target_edge_length": -2.0})


@case("meshing", raises=(InputError, r"downsample"))
def recipe_downsample_zero():
    _recipe({"downsample": 0})


@case("meshing", raises=(InputError, r"segmentation is empty|threshold"))
def mesh_from_volume_nothing_segmented():
    from napari_tissue_cartography.pipeline import mesh_from_volume

    vol = np.zeros((1, 16, 16, 16), np.float32)
    mesh_from_volume(ntc.Volume(vol, (1.0, 1.0, 1.0)), _recipe({"method": "mask", "sigma": 0.0,
                                                               "largest_component": False}))


@case("meshing", raises=(InputError, r"mask: shape"))
def mesh_from_volume_mask_wrong_shape():
    from napari_tissue_cartography.pipeline import mesh_from_volume

    mesh_from_volume(_vol(), _recipe({}), mask=np.ones((4, 4, 4), bool))


@case("meshing", raises=(InputError, r"recipe"))
def mesh_from_volume_recipe_garbage():
    from napari_tissue_cartography.pipeline import mesh_from_volume

    mesh_from_volume(_vol(), "default")


@case("meshing", ok=True)
def mesh_from_volume_ball():
    from napari_tissue_cartography.pipeline import mesh_from_volume

    m = mesh_from_volume(_vol(), _recipe({"sigma": 0.0, "smooth_iterations": 2}))
    assert m.n_faces > 50 and finite(m.vertices)
    assert ntc.mesh_quality(m)["closed"]
