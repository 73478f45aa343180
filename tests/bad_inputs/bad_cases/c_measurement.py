"""Measurement (area_factor, angle_distortion, pixel_jacobian, metric_tensor, measure_labels,
path_length_3d, points_to_3d, tracks_to_3d, points_3d_to_uv, labels_to_vertex_values,
uv_to_pixel, pixel_to_uv)."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, ball_volume, finite, ntc, projection, sheet, sheet_projection, sphere


def _one_row_projection(shape):
    m = sheet(6, 10.0, z=5.0)
    vol = np.ones((1, 12, 12, 12), np.float32)
    return m, ntc.project(vol, m, shape)


@case("measurement", raises=(InputError, r"projection: a 1×8 image .*pass mesh="))
def area_factor_one_row_without_mesh_refused():
    _, p = _one_row_projection((1, 8))
    ntc.area_factor(p)


@case("measurement", ok=True)
def area_factor_one_row_finite():
    m, p = _one_row_projection((1, 8))
    a = ntc.area_factor(p, mesh=m)
    assert np.all(np.isfinite(a[p.mask])) and np.all(a[p.mask] > 0), a


@case("measurement", ok=True)
def area_factor_one_column_finite():
    m, p = _one_row_projection((8, 1))
    a = ntc.area_factor(p, mesh=m)
    assert np.all(np.isfinite(a[p.mask])) and np.all(a[p.mask] > 0), a


@case("measurement", ok=True)
def measure_labels_one_row_nonzero_area():
    m, p = _one_row_projection((1, 8))
    lab = np.zeros((1, 8), int)
    lab[0, 2:6] = 1
    t = ntc.measure_labels(p, lab, mesh=m)
    area = np.asarray(t["area_um2"] if "area_um2" in t else t["area"])
    assert area[0] > 0, t


@case("measurement", ok=True)
def area_factor_sheet_matches_pixel_area():
    m, p = sheet_projection(8)
    a = ntc.area_factor(p)
    # the sheet is 10 x 10 µm on 8 x 8 pixels; a pixel covers (10/8)^2 µm² if the area factor
    # is µm² per pixel, and its sum over the image is the sheet's area
    assert abs(np.nansum(a[p.mask]) - 100.0) / 100.0 < 0.1, np.nansum(a[p.mask])


@case("measurement", ok=True)
def angle_distortion_btc_grid_band_bounded():
    m, p = sheet_projection(16, grid="btc")
    ad = ntc.angle_distortion(p, mesh=m)
    good = ad[np.isfinite(ad)]
    assert good.size and good.max() < 2.0, good.max()


@case("measurement", ok=True)
def pixel_jacobian_btc_grid_band_bounded():
    m, p = sheet_projection(16, grid="btc")
    j = ntc.pixel_jacobian(p, mesh=m)
    assert np.all(np.abs(j[np.isfinite(j)]) < 10), np.nanmax(np.abs(j))


@case("measurement", ok=True)
def angle_distortion_sphere_btc_finite_or_nan():
    vol = ball_volume(24, 9.0)
    m = sphere(r=5.0, center=(11.5, 11.5, 11.5))
    p = ntc.project(vol, m, 32, grid="btc")
    ad = ntc.angle_distortion(p, mesh=m)
    good = ad[np.isfinite(ad)]
    assert good.size and np.percentile(good, 99.9) < 50, np.nanmax(ad)


@case("measurement", raises=(InputError, r"grid"))
def area_factor_grid_unknown():
    ntc.area_factor(projection(8), grid="hex")


@case("measurement", raises=(InputError, r"projection"))
def area_factor_not_a_projection():
    ntc.area_factor(np.zeros((4, 4)))


@case("measurement", raises=(InputError, r"labels"))
def measure_labels_wrong_shape():
    ntc.measure_labels(projection(8), np.zeros((3, 3), int))


@case("measurement", raises=(InputError, r"labels"))
def measure_labels_float_labels():
    ntc.measure_labels(projection(8), np.full((8, 8), 0.5))


@case("measurement", raises=(InputError, r"labels"))
def measure_labels_negative_labels():
    ntc.measure_labels(projection(8), np.full((8, 8), -1))


@case("measurement", raises=(InputError, r"layer"))
def measure_labels_layer_out_of_range():
    ntc.measure_labels(projection(8), np.ones((8, 8), int), layer=5)


@case("measurement", raises=(InputError, r"perimeter_tolerance"))
def measure_labels_tolerance_negative():
    ntc.measure_labels(projection(8), np.ones((8, 8), int), perimeter_tolerance=-1)


@case("measurement", ok=True)
def measure_labels_all_background():
    t = ntc.measure_labels(projection(8), np.zeros((8, 8), int))
    assert len(t) == 0 or len(next(iter(t.values()))) == 0 if isinstance(t, dict) else len(t) == 0


@case("measurement", raises=(InputError, r"step"))
def path_length_step_tiny():
    ntc.path_length_3d(projection(8), np.array([[0, 0], [7, 7.0]]), step=1e-9)


@case("measurement", raises=(InputError, r"step"))
def path_length_step_zero():
    ntc.path_length_3d(projection(8), np.array([[0, 0], [7, 7.0]]), step=0)


@case("measurement", raises=(InputError, r"step"))
def path_length_step_nan():
    ntc.path_length_3d(projection(8), np.array([[0, 0], [7, 7.0]]), step=float("nan"))


@case("measurement", raises=(InputError, r"path_rc"))
def path_length_path_nan():
    ntc.path_length_3d(projection(8), np.array([[0, 0], [np.nan, 7.0]]))


@case("measurement", raises=(InputError, r"path_rc"))
def path_length_path_wrong_shape():
    ntc.path_length_3d(projection(8), np.array([0, 0, 7]))


@case("measurement", ok=True)
def path_length_single_point_zero():
    assert ntc.path_length_3d(projection(8), np.array([[3, 3.0]])) == 0.0


@case("measurement", ok=True)
def path_length_sheet_straight_line():
    m, p = sheet_projection(8)
    L = ntc.path_length_3d(p, np.array([[3.5, 0.5], [3.5, 6.5]]))
    assert abs(L - 6 * 10 / 8) < 0.2, L


@case("measurement", raises=(InputError, r"points_rc"))
def points_to_3d_wrong_shape():
    ntc.points_to_3d(projection(8), np.zeros((2, 1)))


@case("measurement", raises=(InputError, r"points_rc"))
def points_to_3d_nan():
    ntc.points_to_3d(projection(8), np.array([[np.nan, 1.0]]))


@case("measurement", ok=True)
def points_to_3d_outside_image_nan():
    out = ntc.points_to_3d(projection(8), np.array([[100.0, 100.0]]))
    assert np.all(np.isnan(out))


@case("measurement", raises=(InputError, r"tracks"))
def tracks_to_3d_wrong_columns():
    ntc.tracks_to_3d([projection(8)], np.zeros((3, 2)))


@case("measurement", raises=(InputError, r"(tracks|frame|projections)"))
def tracks_to_3d_frame_out_of_range():
    ntc.tracks_to_3d([projection(8)], np.array([[0, 5, 1.0, 1.0]]))


@case("measurement", raises=(InputError, r"points"))
def points_3d_to_uv_wrong_shape():
    ntc.points_3d_to_uv(sphere(), np.zeros((2, 2)))


@case("measurement", raises=(InputError, r"uv"))
def points_3d_to_uv_without_uv():
    m = sphere()
    ntc.points_3d_to_uv(ntc.Mesh(m.vertices, m.faces), np.zeros((1, 3)))


@case("measurement", raises=(InputError, r"labels"))
def labels_to_vertex_values_wrong_shape():
    m, p = sheet_projection(8)
    ntc.labels_to_vertex_values(m, p, np.zeros((2, 2), int))


@case("measurement", raises=(InputError, r"size"))
def uv_to_pixel_size_zero():
    ntc.uv_to_pixel(np.zeros((1, 2)), 0)


@case("measurement", raises=(InputError, r"uv"))
def uv_to_pixel_wrong_shape():
    ntc.uv_to_pixel(np.zeros((1, 3)), 8)


@case("measurement", raises=(InputError, r"grid"))
def uv_to_pixel_grid_unknown():
    ntc.uv_to_pixel(np.zeros((1, 2)), 8, grid="hex")


@case("measurement", ok=True)
def uv_pixel_roundtrip():
    uv = np.array([[0.25, 0.75], [0.5, 0.5]])
    rc = ntc.uv_to_pixel(uv, 16)
    assert np.allclose(ntc.pixel_to_uv(rc, 16), uv)


@case("measurement", raises=(InputError, r"rc"))
def pixel_to_uv_nan():
    ntc.pixel_to_uv(np.array([[np.nan, 0.0]]), 8)


@case("measurement", raises=(InputError, r"size"))
def pixel_to_uv_size_negative():
    ntc.pixel_to_uv(np.zeros((1, 2)), -8)


@case("measurement", ok=True)
def metric_tensor_shape():
    g = ntc.metric_tensor(projection(8))
    assert g.shape[-2:] == (8, 8) or g.shape[:2] == (8, 8)


@case("measurement", raises=(InputError, r"mesh"))
def area_factor_mesh_without_uv():
    m = sphere()
    ntc.area_factor(projection(8), mesh=ntc.Mesh(m.vertices, m.faces))


@case("measurement", ok=True)
def angle_distortion_btc_band_nan_without_mesh(tmp):
    # default path (no mesh=): btc's band pixels lie outside every UV triangle and were σ1/σ2
    # up to 5e5; they are NaN from the projection's own record, also after a file round trip
    from napari_tissue_cartography.measure._distortion import _rasterize_faces

    vol = ball_volume(24, 9.0)
    m = sphere(r=5.0, center=(11.5, 11.5, 11.5))
    p = ntc.project(vol, m, 48, grid="btc")
    inside = np.isfinite(p.positions[0])
    band = inside & (_rasterize_faces(m, p.positions.shape[1:], "btc", where=inside) < 0)
    assert band.sum() > 10
    ntc.write_projection(p, tmp / "p.tif")
    for q in (p, ntc.read_projection(tmp / "p.tif")):
        ad = ntc.angle_distortion(q)
        assert np.all(np.isnan(ad[band])), np.nanmax(ad[band])
        assert np.array_equal(np.isnan(ad), np.isnan(ntc.angle_distortion(q, mesh=m)))
        assert np.nanmax(ad) < 100, np.nanmax(ad)


@case("measurement", ok=True)
def angle_distortion_dilated_pixels_nan():
    m0 = sheet(6, 10.0, z=5.0)
    m = ntc.Mesh(m0.vertices, m0.faces, uv=0.2 + 0.6 * m0.uv, uv_faces=m0.uv_faces)  # a margin to dilate into
    p = ntc.project(np.ones((1, 12, 12, 12), np.float32), m, 16, dilate=2)
    assert p.metadata["n_dilated_pixels"] > 0
    ad = ntc.angle_distortion(p)
    good = ad[np.isfinite(ad)]
    assert good.size and good.max() < 1.01, good.max()
