"""A trainable pixel classifier: scribbles in, per-class probability maps out.

Paint a few voxels of each class (a napari Labels layer: 1 = background, 2 = tissue, ...),
train a random forest on multiscale features of every channel (:func:`train_pixel_classifier`),
then predict the whole volume block by block (:func:`predict_probabilities`): the tissue's
probability goes into :func:`~napari_tissue_cartography.marching_cubes` at level 0.5. A
classifier is saved to and loaded from an ``.npz`` of plain arrays that executes nothing when
loaded (:meth:`PixelClassifier.save`, :func:`load_pixel_classifier`). For interactive use,
:func:`compute_pixel_features` computes the features of every voxel once; train, preview a
slice and predict on that :class:`PixelFeatures` without recomputing them. See docs/classifier.md.
"""

from ._cache import PixelFeatures, compute_pixel_features
from ._forest import PixelClassifier, predict_probabilities, train_pixel_classifier
from ._io import load_pixel_classifier

__all__ = ["PixelClassifier", "train_pixel_classifier", "predict_probabilities", "load_pixel_classifier",
           "PixelFeatures", "compute_pixel_features"]
