"""Real data: an open sheet of btc's neural-tube organoid by a height map."""

import numpy as np

import napari_tissue_cartography as ntc
from napari_tissue_cartography._geometry import topology


def test_organoid_height_map_is_an_open_disk_in_the_tissue(shared_data):
    vol = ntc.read_volume(shared_data / "organoid" / "Neural_tube_organoid_DAPI_betaCat-small.tif")
    assert vol.data.shape == (2, 31, 114, 114)
    m, info = ntc.height_map(vol, channel=1, method="max_std", sigma_um=3.4, bin=2, smoothness=1.0,
                             min_contrast=0.3, return_info=True)
    t = topology(m.faces, m.n_vertices)
    # measured: 680 vertices, one disk (genus 0, one boundary loop), 21 % of the columns
    assert t["n_components"] == 1 and t["genus"] == 0 and len(t["boundary_loops"]) == 1
    assert m.n_vertices > 500 and 0.15 < info["kept"].mean() < 0.3
    # no lid: no vertex on the lateral border planes of the volume
    top = (np.array(vol.shape[1:]) - 1) * vol.spacing
    assert not np.any((m.vertices[:, 1:] <= 0) | (m.vertices[:, 1:] >= top[1:]))
    # in the tissue: 3.4 µm below the sheet, 98 % of the vertices are above Otsu's level (63.7)
    s = ntc.project_vertices(vol, m, channels=[1], offsets=[-3.4])[0, 0]
    assert np.mean(s > 63.7) > 0.95
