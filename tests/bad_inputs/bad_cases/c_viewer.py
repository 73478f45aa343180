"""The viewer API (napari_tissue_cartography.viewer) with viewer=None and napari layers built in
the child: wrong layer kinds, missing layers, bad parameters, nothing written on failure."""

from __future__ import annotations

import numpy as np

from _harness import case, unchanged

from ._common import InputError, OutputExistsError, ntc, sphere

SLOW = 40  # importing napari in the child takes a few seconds on a loaded machine


def _layers():
    import napari.layers as L

    vol = ntc.datasets.synthetic_embryo()
    img = L.Image(np.asarray(vol.data[0]), name="membrane", scale=tuple(vol.spacing))
    m = sphere(r=20.0, center=(60.0, 60.0, 60.0))
    from napari_tissue_cartography.viewer._layers import mesh_to_surface_tuple

    data, kw, _ = mesh_to_surface_tuple(m, "surface")
    surf = L.Surface(data, **{k: v for k, v in kw.items() if k in ("name", "metadata")})
    return L, img, surf


@case("viewer", raises=(InputError, r"path: .*does not exist"), timeout=SLOW)
def load_volume_missing_file(tmp):
    from napari_tissue_cartography import viewer as ntv

    ntv.load_volume(None, tmp / "nope.tif")


@case("viewer", raises=(InputError, r"folder"), timeout=SLOW)
def load_volume_folder(tmp):
    from napari_tissue_cartography import viewer as ntv

    ntv.load_volume(None, tmp)


@case("viewer", raises=(InputError, r"channel_axis"), timeout=SLOW)
def load_volume_channel_axis_out_of_range(tmp):
    import tifffile

    from napari_tissue_cartography import viewer as ntv

    tifffile.imwrite(tmp / "v.tif", np.zeros((3, 2, 4, 5), np.uint8), photometric="minisblack")
    ntv.load_volume(None, tmp / "v.tif", channel_axis=7)


@case("viewer", raises=(InputError, r"kind"), timeout=SLOW)
def load_volume_unknown_kind(tmp):
    import tifffile

    from napari_tissue_cartography import viewer as ntv

    tifffile.imwrite(tmp / "v.tif", np.zeros((3, 4, 5), np.uint8))
    ntv.load_volume(None, tmp / "v.tif", kind="movie")


@case("viewer", raises=(TypeError, r"positional"), timeout=SLOW)
def compute_uv_positional_method():
    from napari_tissue_cartography import viewer as ntv

    _, _, surf = _layers()
    ntv.compute_uv(None, surf, "sphere")  # keyword-only: a clear TypeError, never a silent misuse


@case("viewer", raises=(InputError, r"method"), timeout=SLOW)
def compute_uv_unknown_method():
    from napari_tissue_cartography import viewer as ntv

    _, _, surf = _layers()
    ntv.compute_uv(None, surf, method="origami")


@case("viewer", raises=(InputError, r"points"), timeout=SLOW)
def compute_uv_seam_without_points():
    from napari_tissue_cartography import viewer as ntv

    _, _, surf = _layers()
    ntv.compute_uv(None, surf, method="seam from points")


@case("viewer", raises=(InputError, r"(?i)surface|UV"), timeout=SLOW)
def project_onto_an_image_layer():
    from napari_tissue_cartography import viewer as ntv

    _, img, _ = _layers()
    ntv.project_to_layers(None, img, img, size=16)


@case("viewer", raises=(InputError, r"UV"), timeout=SLOW)
def project_onto_a_surface_without_uv():
    import napari.layers as L

    from napari_tissue_cartography import viewer as ntv

    _, img, _ = _layers()
    m = sphere(r=20.0, center=(60.0, 60.0, 60.0))
    plain = L.Surface((m.vertices, m.faces), name="plain")
    ntv.project_to_layers(None, img, plain, size=16)


@case("viewer", raises=(InputError, r"offsets"), timeout=SLOW)
def project_bad_offsets():
    from napari_tissue_cartography import viewer as ntv

    _, img, surf = _layers()
    ntv.project_to_layers(None, img, surf, size=16, offsets="two, four")


@case("viewer", raises=(InputError, r"size"), timeout=SLOW)
def project_size_zero():
    from napari_tissue_cartography import viewer as ntv

    _, img, surf = _layers()
    ntv.project_to_layers(None, img, surf, size=0)


@case("viewer", raises=(InputError, r"image|Image"), timeout=SLOW)
def mesh_volume_no_layer():
    from napari_tissue_cartography import viewer as ntv

    ntv.mesh_volume(None, None)


@case("viewer", raises=(InputError, r"method"), timeout=SLOW)
def mesh_volume_unknown_method():
    from napari_tissue_cartography import viewer as ntv

    _, img, _ = _layers()
    ntv.mesh_volume(None, img, method="magic")


@case("viewer", raises=(InputError, r"nothing to save"), timeout=SLOW)
def save_results_nothing(tmp):
    from napari_tissue_cartography import viewer as ntv

    with unchanged(tmp):
        ntv.save_results(tmp, basename="x")


@case("viewer", raises=(InputError, r"exists"), timeout=SLOW)
def save_results_refuses_to_overwrite(tmp):
    from napari_tissue_cartography import viewer as ntv

    _, _, surf = _layers()
    (tmp / "x.obj").write_text("keep")
    with unchanged(tmp):
        ntv.save_results(tmp, basename="x", surface_layer=surf)


@case("viewer", raises=(InputError, r"basename"), timeout=SLOW)
def save_results_basename_with_a_slash(tmp):
    from napari_tissue_cartography import viewer as ntv

    _, _, surf = _layers()
    with unchanged(tmp):
        ntv.save_results(tmp, basename="a/b", surface_layer=surf)


@case("viewer", ok=True, timeout=SLOW)
def projection_of_foreign_layer_is_none():
    from napari_tissue_cartography import viewer as ntv

    _, img, surf = _layers()
    assert ntv.projection_of(img) is None and ntv.projection_of(object()) is None


@case("viewer", raises=(InputError, r"offsets"), timeout=SLOW)
def parse_offsets_inverted_range():
    from napari_tissue_cartography import viewer as ntv

    ntv.parse_offsets("2:-2:1")


@case("viewer", raises=(InputError, r"seam_layers: layer 'membrane' is .*expected a Points layer"), timeout=SLOW)
def compute_uv_seam_layers_not_points():
    from napari_tissue_cartography import viewer as ntv

    _, img, surf = _layers()
    ntv.compute_uv(None, surf, method="seam from points", seam_layers=[img])


@case("viewer", raises=(InputError, r"fixed boundary"), timeout=SLOW)
def compute_uv_disk_harmonic_free():
    from napari_tissue_cartography import viewer as ntv

    L, _, surf = _layers()
    v = surf.data[0]
    seam = L.Points(v[[0, len(v) - 1]], name="seam")
    ntv.compute_uv(None, surf, method="seam from points", seam_layers=[seam], solver="harmonic", boundary="free")


@case("viewer", ok=True, timeout=SLOW)
def compute_uv_two_seams_beside():
    from napari_tissue_cartography import viewer as ntv

    L, _, surf = _layers()
    v = surf.data[0]
    s1 = L.Points(v[[0, len(v) - 1]], name="s1")
    s2 = L.Points(v[[len(v) // 2, len(v) // 2 + 5]], name="s2")
    tuples = ntv.compute_uv(None, surf, method="seam from points", seam_layers=[s1, s2], solver="slim",
                            boundary="free", beside=True, checker=True)
    names = [t[1]["name"] for t in tuples]
    assert names[0] == "surface" and "surface UV map" in names and "surface seam paths" in names
    assert tuples[0][1]["metadata"]["ntc_uv_quality"]["n_flipped"] == 0
    assert tuples[0][1]["metadata"]["ntc_uv_seams"] == 2


# --- transfer_surfaces (the Align and transfer widget's function) ---

@case("viewer", raises=(InputError, r"targets: select"), timeout=SLOW)
def transfer_surfaces_no_targets():
    from napari_tissue_cartography import viewer as ntv

    _, _, surf = _layers()
    ntv.transfer_surfaces(None, surf, [])


@case("viewer", raises=(InputError, r"targets: layer 'membrane' is not a Surface layer"), timeout=SLOW)
def transfer_surfaces_onto_an_image_layer():
    from napari_tissue_cartography import viewer as ntv

    _, img, surf = _layers()
    ntv.transfer_surfaces(None, surf, [img])


@case("viewer", raises=(InputError, r"UV"), timeout=SLOW)
def transfer_surfaces_reference_without_uv():
    from napari_tissue_cartography import viewer as ntv

    L, _, surf = _layers()
    plain = L.Surface((surf.data[0], surf.data[1]), name="plain")
    ntv.transfer_surfaces(None, plain, [surf])


@case("viewer", raises=(InputError, r"mode"), timeout=SLOW)
def transfer_surfaces_mode_unknown():
    from napari_tissue_cartography import viewer as ntv

    _, _, surf = _layers()
    ntv.transfer_surfaces(None, surf, [surf], mode="all-to-one")


@case("viewer", ok=True, timeout=SLOW)
def transfer_surfaces_onto_a_shifted_copy():
    from napari_tissue_cartography import viewer as ntv

    L, _, surf = _layers()
    moved = L.Surface((surf.data[0] + 3.0, surf.data[1]), name="moved")
    tuples, table = ntv.transfer_surfaces(None, surf, [moved], method="affine")
    assert [t[1]["name"] for t in tuples] == ["moved (UV)"] and bool(table["ok"].all()), table["reason"]
