"""Tests of uv._atlas: xatlas atlases and packing."""

from __future__ import annotations

import numpy as np
import pytest

from napari_tissue_cartography import datasets
from napari_tissue_cartography import uv as U
from napari_tissue_cartography.types import InputError, Mesh


def test_xatlas_atlas_on_a_small_mesh():
    m = datasets.ellipsoid_mesh(n_lat=12, n_lon=24)
    out = U.uv_atlas(m)
    assert np.array_equal(out.faces, m.faces) and np.array_equal(out.vertices, m.vertices)
    q = U.uv_quality(out)
    assert q["n_flipped"] == 0 and q["n_degenerate_uv"] == 0
    assert out.uv.min() >= 0 and out.uv.max() <= 1
    assert q["n_charts"] > 1 and q["conformal_p95"] < 1.5
    # packing charts made otherwise: the tube's three charts keep their shapes
    e = datasets.ellipsoid_mesh(semi_axes=(10.0, 30.0, 10.0), n_lat=24, n_lon=24)
    tube = U.uv_tube(e)
    packed = U.uv_atlas(tube, pack_only=True)
    qp, qt = U.uv_quality(packed), U.uv_quality(tube)
    assert qp["n_charts"] == 3 and qp["n_flipped"] == 0
    np.testing.assert_allclose(qp["conformal_distortion_per_face"], qt["conformal_distortion_per_face"], rtol=1e-3)
    with pytest.raises(InputError, match="pack_only"):
        U.uv_atlas(m.copy(uv=None), pack_only=True)
