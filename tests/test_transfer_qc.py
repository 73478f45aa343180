"""Transfer QC (transfer/qc.py): transfer_qc, qc_table, plot_qc; the one flip and distortion
definition."""

from __future__ import annotations

import numpy as np
import pytest
import xml.etree.ElementTree as ET

from _transfer_cases import *  # noqa: F401,F403 -- the shared surfaces and fixtures
from _transfer_cases import _movie, _read, _rot  # noqa: F401
from napari_tissue_cartography import transfer as T
from napari_tissue_cartography.errors import ComputationError, InputError
from napari_tissue_cartography.types import Mesh

# ----------------------------------------------------------------------------------------
# QC
# ----------------------------------------------------------------------------------------
def test_qc_identity_and_flags(sphere_case, tmp_path):
    ref, _, _ = sphere_case
    qc = T.transfer_qc(ref, ref, ref)
    assert qc["mean_distance"] < 1e-9 and qc["hausdorff"] < 1e-9
    assert qc["inverted"] == 0 and not qc["mirror"]
    assert qc["conformal_max"] == pytest.approx(1.0, abs=1e-6)
    assert qc["area_log_std"] < 1e-9 and qc["angle_error_deg"] < 1e-6
    assert qc["ok"] and qc["reason"] == ""
    # a mirrored copy (same faces): flagged as a mirror flip
    mir = ref.copy(vertices=ref.vertices * [1, 1, -1])
    q2 = T.transfer_qc(mir, Mesh(mir.vertices, mir.faces), ref)
    assert q2["mirror"] and not q2["ok"] and "mirror" in q2["reason"]
    # far from the target: distance flagged (0.1 × edge length default)
    off = ref.copy(vertices=ref.vertices * 1.05)
    q3 = T.transfer_qc(off, ref, ref)
    assert not q3["ok"] and "distance" in q3["reason"]
    assert q3["mean_distance"] == pytest.approx(np.mean(np.linalg.norm(ref.vertices, axis=1)) * 0.05, rel=0.2)
    # stretched: area ratio and conformal distortion seen
    st = ref.copy(vertices=ref.vertices * [1.5, 1, 1])
    q4 = T.transfer_qc(st, Mesh(st.vertices, st.faces), ref)
    assert q4["conformal_max"] > 1.3 and q4["area_log_std"] > 0.05
    with pytest.raises(InputError, match="faces"):
        T.transfer_qc(Mesh(ref.vertices[:3], [[0, 1, 2]]), ref, ref)
    tab = T.qc_table([dict(qc, frame=1), dict(q3, frame=0)])
    assert list(tab["frame"]) == [0, 1] and list(tab.columns[:3]) == ["frame", "ok", "reason"]
    p = T.plot_qc(tab, tmp_path / "qc.svg")
    root = ET.parse(p).getroot()
    assert root.tag.endswith("svg")
    # matplotlib's SVG: one group per curve (6 series over the 3 panels) ...
    ids = [e.get("id", "") for e in root.iter() if e.tag.endswith("g")]
    assert len([i for i in ids if i.startswith("qc-line-")]) == 6
    # ... and the failing frame is shaded: one shading per panel
    assert sorted(i for i in ids if i.startswith("qc-fail-")) == ["qc-fail-0-0", "qc-fail-1-0", "qc-fail-2-0"]
    png = T.plot_qc(tab, tmp_path / "qc.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert T.plot_qc(tab, tmp_path / "qc.pdf").read_bytes()[:4] == b"%PDF"
    with pytest.raises(InputError, match="path"):
        T.plot_qc(tab, tmp_path / "qc.gif")
    with pytest.raises(InputError, match="does not exist"):
        T.plot_qc(tab, tmp_path / "nowhere" / "qc.svg")
