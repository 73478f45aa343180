"""Conformal transfer (transfer/_conformal.py): topology checks."""

from __future__ import annotations

import numpy as np
import pytest

from _transfer_cases import *  # noqa: F401,F403 -- the shared surfaces and fixtures
from _transfer_cases import _movie, _read, _rot  # noqa: F401
from _transfer_cases import old_distortion, old_inverted_faces, old_mean_edge, old_rotvec, old_similarity  # noqa: F401
from _transfer_cases import folded, old_uniform_laplacian  # noqa: F401
from napari_tissue_cartography import transfer as T
from napari_tissue_cartography.errors import ComputationError, InputError
from napari_tissue_cartography.types import Mesh

def test_conformal_refuses_other_topology(sphere_case, tube_case):
    ref, tgt, _ = sphere_case
    tref, _, _ = tube_case
    with pytest.raises(InputError, match="topology"):
        T.transfer_uv(ref, Mesh(tref.vertices * 0.7, tref.faces), "conformal", max_rigid_distance=1e9)
    torus = trimesh.creation.torus(20.0, 8.0)
    tor = Mesh(np.asarray(torus.vertices), np.asarray(torus.faces))
    with pytest.raises(InputError, match="genus"):
        T.transfer_uv(tor, tor, "conformal")


