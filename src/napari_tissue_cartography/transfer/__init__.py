"""Carry a UV map from one surface to another: rigid, shrink-wrap and conformal transfer.

A time-lapse is meshed frame by frame, each frame with its own triangulation. The user draws
one UV map on a key frame; :func:`transfer_uv` deforms that *reference* mesh (same faces, same
UV map) onto another frame's surface, and :func:`propagate_uv` chains it through a movie
(k → k±1 → ...), so that the projected movie has a layout that never moves.

Methods
-------
``"rigid"``
    Centroid + inertia frame pre-alignment (the four proper sign choices of the principal
    axes and the identity are tried; a mirror image is detected and refused, never
    returned), then symmetric ICP (point-to-plane with a point-to-point term, outlier
    rejection, the close candidates each refined), optionally with a uniform scale.
``"shrinkwrap"``
    Rigid, then closest-point projection onto the target surface alternated with a Laplacian
    relaxation of the displacement field (tangent-plane projections in between, one exact
    closest-point query at the end, so the vertices lie on the target); inverted triangles
    are detected against the target normals, repaired by local relaxation and reported.
``"affine"``
    The rigid (similarity) step, then an affine ICP (least-squares affine update: anisotropic
    scale and shear, det > 0 and condition number ≤ 6 enforced), then the shrink-wrap: for a
    reference of other proportions than the target (an atlas, another sample).
``"conformal"``
    Both surfaces are mapped conformally to a common domain according to their topology
    (one boundary loop: the unit disk; closed or several loops: the sphere, the holes being
    capped first, conformalized mean-curvature flow), aligned by the best Möbius
    transformation (correspondences from the rigid pre-alignment), and each reference vertex
    is carried to the target triangle that covers its image.

``landmarks=(ref_points, target_points)`` (µm, matched by order, ≥ 3 off one line) work with
every method: their Procrustes fit starts the rigid step and they are weighted pairs in every
ICP iteration.

Quality control: :func:`transfer_qc` (one frame; it sees tangential sliding by comparing with
:func:`predict_positions`, an affine alignment of its own), :func:`qc_table`, :func:`plot_qc`.
:func:`transfer_with_report` returns the rigid transform and the inversion counts with the mesh.

All coordinates are µm in (Z, Y, X) order, as everywhere in the package (docs/conventions.md).

The implementation is split by algorithm family: ``_target`` (the target surface query
structure and input checks), ``_rigid``, ``_shrinkwrap`` (with the inversion repair),
``_conformal``, ``_api`` (one transfer), ``qc`` and ``propagate``.
"""

from ._api import METHODS, transfer_uv, transfer_with_report
from ._rigid import RigidResult, rigid_align
from .propagate import propagate_uv, transfer_to_each
from .qc import QC_THRESHOLDS, plot_qc, predict_positions, qc_in_words, qc_table, transfer_qc

__all__ = [
    "transfer_uv",
    "transfer_with_report",
    "rigid_align",
    "RigidResult",
    "transfer_qc",
    "predict_positions",
    "qc_table",
    "plot_qc",
    "propagate_uv",
    "transfer_to_each",
    "qc_in_words",
    "QC_THRESHOLDS",
    "METHODS",
]
