"""napari-tissue-cartography: tissue cartography for napari and Python.

Segment the surface of a curved tissue in a 3D/4D microscopy volume, mesh it, unwrap it to a
UV map, project the volume onto the UV plane in several layers along the normals, carry the
map through a time-lapse, and measure in 2D with the map's distortion corrected.

All public names live here and import without Qt or napari::

    import napari_tissue_cartography as ntc

They are declared once, in ``__init__.pyi``, and loaded lazily: ``import
napari_tissue_cartography`` imports none of scipy, scikit-image, libigl, numba, trimesh, dask,
pandas, h5py or tifffile; a stage's dependencies load when its first name is used.

Coordinates: volumes are (C, Z, Y, X); ``spacing`` is µm per voxel (Z, Y, X); mesh vertices
are µm in (Z, Y, X) order with voxel ``i`` at ``i * spacing``; UVs live in the unit square.
"""

import lazy_loader as _lazy

from ._version import __version__  # noqa: F401 -- cheap, and read by packaging tools

__getattr__, __dir__, __all__ = _lazy.attach_stub(__name__, __file__)
