"""Real data: the organoid's apical sheet through the mesh widget's steps (height map, then
snap to the signal), headless; the GUI route is tests/napari/test_tissue_widgets.py."""

import numpy as np
from skimage.filters import threshold_otsu

import napari_tissue_cartography as ntc
from napari_tissue_cartography._geometry import topology
from napari_tissue_cartography.viewer import _steps as s
from napari_tissue_cartography.viewer._worker import drain


def test_organoid_apical_sheet_by_height_map_and_snap(shared_data):
    vol = ntc.read_volume(shared_data / "organoid" / "Neural_tube_organoid_DAPI_betaCat-small.tif")
    bc = ntc.Volume(np.asarray(vol.data[1:2]), vol.spacing, ["beta-catenin"])
    (_, kw, _), = drain(s.height_mesh_step(bc, method="local std maximum", sigma_um=3.4, bin=2, smoothness=1.0,
                                           min_contrast=0.3, name="apical"))
    sheet = kw["metadata"]["ntc_mesh"]
    (_, kw2, _), = drain(s.refine_step(sheet, bc, search_um=4.0, target="intensity maximum", smoothness=2.0,
                                       iterations=2, name="apical snapped"))
    apical = kw2["metadata"]["ntc_mesh"]
    b = np.asarray(bc.data[0], float)
    otsu = threshold_otsu(b)
    assert abs(otsu - 72.7) < 0.5

    def on_signal(m):
        return float(np.mean(ntc.project_vertices(bc, m, offsets=[0.0])[0, 0] > otsu))

    # measured: 95.4 % (height map) and 97.5 % (snapped) of the vertices on beta-catenin above Otsu
    assert on_signal(sheet) > 0.93 and on_signal(apical) > 0.96
    vals = ntc.project_vertices(bc, apical, offsets=[0.0])[0, 0]
    assert np.median(vals) > 1.4 * np.percentile(b, 95)  # the bright apical ring: 262 vs 170
    # the open sheet: one disk, UV kept, no lid on the border planes
    t = topology(apical.faces, apical.n_vertices)
    assert t["n_components"] == 1 and t["genus"] == 0 and len(t["boundary_loops"]) == 1
    assert apical.n_vertices == 680 and apical.has_uv and np.array_equal(apical.faces, sheet.faces)
    top = (np.array(bc.shape[1:]) - 1) * bc.spacing
    assert not np.any((apical.vertices <= 1e-6) | (apical.vertices >= top - 1e-6))
    # on the lumen's roof, not the organoid's outside: the sheet lies within the lumen's
    # lateral extent and between z = 20 and 50 µm (the lumen spans about 25-75 µm in Z)
    assert 20 < np.median(apical.vertices[:, 0]) < 50
    q = kw2["metadata"]["ntc_refine"]
    assert 1.0 < q["mean_move_um"] < 4.0
