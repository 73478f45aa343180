"""Segment with a trainable pixel classifier: scribbles, Train, a live preview, Predict.

A thin widget over :mod:`._classifier_steps` (see :mod:`._base`). The features of the chosen
volume are computed once, at the first Train (or preview after loading a classifier), and kept
while the volume stays the same: retraining after more strokes and the preview of the shown
slice then take the forest alone. The probability layer that Predict makes goes into
"Segment and mesh" (threshold 0.5, Otsu off).
"""

from __future__ import annotations

import numpy as np
from magicgui.widgets import CheckBox, FileEdit, Label, PushButton, SpinBox

from ..classifier import load_pixel_classifier
from ..classifier._cache import table_fits
from ..errors import InputError
from . import _api as api
from . import _classifier_steps as cs
from ._base import _StepWidget, new_name, status_label
from ._layers import AXES_KEY, TIME_AXES, _displayed_frame, layers_to_volume

_HELP = ("Paint label 1 on the surface / foreground, label 2 on background (more labels: more classes); "
         "Train, check the preview on the shown slice, paint where it is wrong, then Predict.")


class ClassifierWidget(_StepWidget):
    """Scribbles Labels layer → random-forest classifier → probability Image layer."""

    what = "Pixel classifier"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer, labels=True)
        self.layer = self._layer_box("image", ("image",))
        self.scribbles = self._layer_box("scribbles", ("labels",), optional=True)
        self.add_scribbles_button = PushButton(text="Add scribbles layer")
        self.n_trees = SpinBox(label="trees", value=100, min=1, max=1000)
        self.live = CheckBox(text="live preview on the shown slice (retrain as you paint)", value=True)
        self.train_button = PushButton(text="Train")
        self.predict_button = PushButton(text="Predict (whole volume, every frame)")
        self.path = FileEdit(label="classifier file", mode="w", filter="*.npz")
        self.overwrite = CheckBox(text="overwrite", value=False)
        self.save_button = PushButton(text="Save classifier")
        self.load_button = PushButton(text="Load classifier")
        self.quality = status_label()
        self.add_scribbles_button.changed.connect(self.add_scribbles)
        self.train_button.changed.connect(self.train)
        self.predict_button.changed.connect(self.predict)
        self.save_button.changed.connect(self.save)
        self.load_button.changed.connect(self.load)
        self._busy_buttons = [self.train_button, self.predict_button, self.load_button, self.add_scribbles_button]
        help_label = Label(value=_HELP)
        help_label.native.setWordWrap(True)
        self.extend([self.layer, self.add_scribbles_button, self.scribbles, help_label, self.n_trees, self.live,
                     self.train_button, self.predict_button, self._cancel, self._status, self.quality,
                     self.path, self.overwrite, self.save_button, self.load_button])
        self.classifier = None
        self.features = None
        self._features_key = None
        self.preview_layer = None
        self._watched = None
        from qtpy.QtCore import QTimer

        # repaints and slider moves come in bursts: act once they pause
        self._preview_timer = QTimer()
        self._preview_timer.setSingleShot(True)
        self._preview_timer.setInterval(80)
        self._preview_timer.timeout.connect(self.update_preview)
        self._retrain_timer = QTimer()
        self._retrain_timer.setSingleShot(True)
        self._retrain_timer.setInterval(400)
        self._retrain_timer.timeout.connect(self._retrain_live)
        self.viewer.dims.events.current_step.connect(self._dims_changed)
        self.viewer.dims.events.ndisplay.connect(self._dims_changed)
        self.scribbles.changed.connect(self._watch_scribbles)

    # inputs ----------------------------------------------------------------------------------
    def _volume(self):
        """(layer, Volume of the shown frame, frame index or None), or an InputError."""
        lay = self.layer.value
        if lay is None:
            raise InputError("image: no Image layer chosen")
        vol = layers_to_volume(lay)
        frame = None
        if lay.data.ndim == 4 and (lay.metadata or {}).get(AXES_KEY) == TIME_AXES:
            frame = _displayed_frame(lay, lay.data.shape[0])
        return lay, vol, frame

    def _key(self, lay, frame):
        return (id(lay), id(lay.data), frame)

    def _cached(self, lay, frame):
        return self.features if self._features_key == self._key(lay, frame) else None

    def _scribble_data(self, vol):
        lab = self.scribbles.value
        if lab is None:
            raise InputError("scribbles: no Labels layer chosen (press 'Add scribbles layer' and paint)")
        data = np.asarray(lab.data)
        if data.shape != tuple(vol.data.shape[1:]):
            raise InputError(f"scribbles: layer {lab.name!r} has shape {data.shape}, the volume {tuple(vol.data.shape[1:])}")
        return data

    # scribbles -------------------------------------------------------------------------------
    def add_scribbles(self, _=None):
        """A Labels layer on the chosen image's grid, in paint mode with label 1."""
        try:
            lay, vol, _frame = self._volume()
        except InputError as exc:
            self._fail(exc)
            return None
        name = new_name(self.viewer, f"{lay.name} scribbles")
        sp = tuple(float(s) for s in vol.spacing)
        lab = self.viewer.add_labels(np.zeros(tuple(vol.data.shape[1:]), np.uint8), name=name, scale=sp,
                                     metadata={"ntc_spacing": sp})
        lab.selected_label = cs.FOREGROUND
        lab.brush_size = 6
        lab.mode = "paint"
        self.scribbles.value = lab
        self._status.value = "paint label 1 (surface) and label 2 (background), then Train"
        return lab

    def _watch_scribbles(self, _=None):
        lab = self.scribbles.value
        if self._watched is not None:
            for ev in ("paint", "data"):
                if hasattr(self._watched.events, ev):
                    getattr(self._watched.events, ev).disconnect(self._scribbles_changed)
        self._watched = lab
        if lab is not None:
            for ev in ("paint", "data"):
                if hasattr(lab.events, ev):
                    getattr(lab.events, ev).connect(self._scribbles_changed)

    def _scribbles_changed(self, _e=None):
        if self._alive() and self.classifier is not None and self.features is not None:
            self._retrain_timer.start()

    def _retrain_live(self):
        if self.worker is None:
            self.train()

    # train -------------------------------------------------------------------------------------
    def train(self, _=None):
        """Features (once per volume), then the forest on the scribbled voxels, in a worker."""
        try:
            lay, vol, frame = self._volume()
            scr = self._scribble_data(vol)
        except InputError as exc:
            self._fail(exc)
            return None
        key = self._key(lay, frame)

        def done(result):
            self.features, self.classifier = result
            self._features_key = key
            self._show_quality()
            self.update_preview()

        return self._run(cs.features_and_train_step, vol, scr, features=self._cached(lay, frame),
                         n_estimators=self.n_trees.value, on_done=done, total=0, what="Train")

    def _show_quality(self):
        self.quality.value = cs.classifier_quality_text(self.classifier)
        for msg in cs.classifier_quality_warnings(self.classifier):
            self._warn(msg)

    # preview -----------------------------------------------------------------------------------
    def _slice(self, lay):
        """(volume axis, index) of the slice the viewer shows, or None (3D view)."""
        if self.viewer.dims.ndisplay != 2:
            return None
        nd = lay.ndim
        hidden = [a - (self.viewer.dims.ndim - nd) for a in self.viewer.dims.not_displayed]
        vol_axes = [a - (nd - 3) for a in hidden if a >= nd - 3]
        if len(vol_axes) != 1:
            return None
        ax = vol_axes[0]
        idx = int(np.round(lay.world_to_data(self.viewer.dims.point[-nd:])[nd - 3 + ax]))
        if not 0 <= idx < lay.data.shape[nd - 3 + ax]:
            return None
        return ax, idx

    def _dims_changed(self, _e=None):
        if self.classifier is not None:
            self._preview_timer.start()

    def _alive(self) -> bool:
        try:
            return bool(self.live.value)
        except RuntimeError:  # the widget was deleted (viewer closing)
            return False

    def update_preview(self):
        """The foreground probability on the shown slice (the forest alone, on the cached
        features): nothing without a classifier, features of this volume, or in 3D view."""
        if self.classifier is None or not self._alive():
            return None
        lay = self.layer.value
        if lay is None:
            return None
        frame = (_displayed_frame(lay, lay.data.shape[0])
                 if lay.data.ndim == 4 and (lay.metadata or {}).get(AXES_KEY) == TIME_AXES else None)
        feats = self._cached(lay, frame)
        where = self._slice(lay)
        if feats is None or where is None:
            return None
        ax, idx = where
        try:
            p = cs.preview_slice(self.classifier, feats, ax, idx)
        except InputError as exc:
            self._fail(exc)
            return None
        pl = self.preview_layer
        if pl is None or pl not in self.viewer.layers or pl.data.shape != feats.shape:
            sp = tuple(float(s) for s in feats.spacing)
            pl = self.viewer.add_image(np.zeros(feats.shape, np.float32), name=new_name(self.viewer, f"{lay.name} preview"),
                                       scale=sp, colormap="inferno", contrast_limits=(0.0, 1.0), opacity=0.6,
                                       blending="additive", metadata={"ntc_spacing": sp, "ntc_preview": True})
            self.preview_layer = pl
            # keep painting on the scribbles, not on the preview
            if self.scribbles.value is not None:
                self.viewer.layers.selection.active = self.scribbles.value
        sl = [slice(None)] * 3
        sl[ax] = idx
        pl.data[tuple(sl)] = p
        pl.refresh()
        return p

    # predict -----------------------------------------------------------------------------------
    def predict(self, _=None):
        """The foreground probability of the whole volume (of every frame of a time-lapse)."""
        try:
            if self.classifier is None:
                raise InputError("classifier: none yet; Train (or Load a classifier) first")
            lay, vol, frame = self._volume()
        except InputError as exc:
            self._fail(exc)
            return None
        frames = lay.data if frame is not None else None
        feats = self._cached(lay, frame)
        name = new_name(self.viewer, f"{lay.name} probability")
        clf, hist = self.classifier, api._history([lay])

        def gen_step():
            f = feats
            if f is None and frames is None:
                if not table_fits(vol, sigmas_um=clf.sigmas_um, features=clf.groups):
                    # too large for the feature table: the block route
                    tuples = yield from cs.predict_step(clf, features=vol, name=name, history=hist)
                    return None, tuples
                # features once: kept for the preview and for predicting again
                f = yield from cs.features_step(vol, sigmas_um=clf.sigmas_um, groups=clf.groups)
            tuples = yield from cs.predict_step(clf, features=f, frames=frames, frame=frame, spacing=vol.spacing,
                                                name=name, history=hist)
            return f, tuples

        key = self._key(lay, frame)

        def done(result):
            f, tuples = result
            if f is not None and self._cached(lay, frame) is None:
                self.features, self._features_key = f, key
            added = self._add(tuples)
            if self.preview_layer is not None and self.preview_layer in self.viewer.layers:
                self.preview_layer.visible = False
            self.viewer.layers.selection.active = added[0]
            p = np.asarray(tuples[0][0])
            self.quality.value = (cs.classifier_quality_text(self.classifier)
                                  + f"\npredicted: {100 * float(np.mean(p > 0.5)):.1f} % of the voxels are label "
                                  f"{cs.FOREGROUND} (probability > 0.5); mesh '{added[0].name}' in Segment and mesh "
                                  "at threshold 0.5")

        return self._run(gen_step, on_done=done, total=0, what="Predict")

    # files -------------------------------------------------------------------------------------
    def save(self, _=None):
        try:
            if self.classifier is None:
                raise InputError("classifier: none yet; Train first")
            path = self.path.value
            if path is None or str(path) in ("", "."):
                raise InputError("classifier file: choose a file name (.npz)")
            p = self.classifier.save(path, overwrite=self.overwrite.value)
        except (InputError, OSError) as exc:
            self._fail(exc)
            return None
        self._status.value = f"classifier saved to {p}"
        return p

    def load(self, _=None):
        try:
            path = self.path.value
            if path is None or str(path) in ("", "."):
                raise InputError("classifier file: choose a classifier file (.npz)")
            clf = load_pixel_classifier(path)
        except (InputError, OSError) as exc:
            self._fail(exc)
            return None
        self.classifier = clf
        lay = self.layer.value
        if self.features is not None and (self.features.sigmas_um, self.features.groups) != (clf.sigmas_um, clf.groups):
            self.features, self._features_key = None, None
        self._status.value = f"classifier loaded from {path}"
        self._show_quality()
        if lay is not None and self.live.value and self.features is None:
            try:
                fits = table_fits(self._volume()[1], sigmas_um=clf.sigmas_um, features=clf.groups)
            except InputError:
                fits = False
            if fits:
                return self._compute_features_for_preview()
        self.update_preview()
        return None

    def _compute_features_for_preview(self):
        try:
            lay, vol, frame = self._volume()
        except InputError as exc:
            self._fail(exc)
            return None
        key = self._key(lay, frame)

        def done(f):
            self.features, self._features_key = f, key
            self.update_preview()

        return self._run(cs.features_step, vol, sigmas_um=self.classifier.sigmas_um, groups=self.classifier.groups,
                         on_done=done, total=0, what="Features")
