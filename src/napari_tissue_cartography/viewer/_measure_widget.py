"""Measure and Distortion dock widgets (Plugins ▸ Tissue Cartography ▸ 10 Measure / 10 Distortion).

* :class:`MeasureWidget`: a Labels layer drawn or segmented on a projection + the projection
  → :func:`~napari_tissue_cartography.measure_labels` in a worker → the table goes to the
  Labels layer's ``features`` (hover a cell to see its values in the status bar), to a table
  dock beside the viewer, and to a CSV file on request.
* :class:`DistortionWidget`: a projection → Image layers of the true area per pixel (µm²)
  and the angle distortion σ1/σ2, overlaid on the projection (same scale and translate); a
  surface → its curvature (mean, Gaussian, principal; 1/µm) and its thickness to a second
  surface (apical to basal, µm) as vertex colours and as maps on the projection's grid, which
  the Save step writes beside the projection.

The projection is found in an Image layer's ``metadata["ntc_projection"]`` (layers made by
the project widget, or opened from a projection file); a plain positions Image layer
(3, H, W), µm, is accepted too (geometry only, no intensity columns).

Movies (a Time-lapse result, or a movie store opened with the plugin's reader: layers
``(L, T, 1, H, W)`` carrying every frame's Projection): a ``(T, H, W)`` (or ``(T, 1, H, W)``,
which overlays the movie in the viewer) Labels layer is measured frame by frame, each frame
with its own geometry, into one table with a ``frame`` column; Points and Tracks drawn on
the movie are mapped to 3D through their own frame's positions (:func:`annotations_to_3d`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from magicgui.widgets import CheckBox, FileEdit, PushButton, SpinBox
from napari.utils.notifications import show_error, show_info

from ..measure import (
    angle_distortion,
    area_factor,
    labels_to_vertex_values,
    measure_labels,
    path_length_3d,
    points_to_3d,
    tracks_to_3d,
)
from ..errors import InputError
from ..types import Projection
from ._layers import add_layer_tuples, layer_kind, projection_or_none, surface_to_mesh
from ._movie import movie_frames, movie_source
from ._measure import (  # noqa: F401 -- layer_geometry & co. were importable from here
    _is_projection_source,
    _labels_plane,
    annotations_to_3d,
    CURVATURE_FIELDS,
    attach_maps,
    curvature_step,
    layer_geometry,
    layer_to_pixels,
    measure_movie_labels,
    movie_labels,
    thickness_step,
    write_csv_atomic,
)
from ._base import _StepWidget, new_base_name, status_label
from ._worker import error_message

__all__ = ["MeasureWidget", "DistortionWidget", "layer_geometry", "write_csv_atomic", "layer_to_pixels",
           "movie_labels", "measure_movie_labels", "annotations_to_3d"]


def _measure_step(geom, labels, intensity: bool):
    yield "measuring labels"
    df = measure_labels(geom, labels, intensity=intensity)
    return df


def _distortion_step(geom):
    yield "area factor"
    a = area_factor(geom)
    yield "angle distortion"
    c = angle_distortion(geom)
    return a, c


class MeasureWidget(_StepWidget):
    """Measure a Labels layer on a projection: true areas, perimeters, centroids, … → table."""

    what = "measure labels"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer)
        self.labels_box = self._layer_box("labels", ("labels",))
        self.projection_box = self._layer_box("projection", ("image",), pred=_is_projection_source)
        self.intensity = CheckBox(value=True, text="mean intensity per channel and layer")
        self.measure_button = PushButton(text="Measure")
        self.measure_button.changed.connect(self.run)
        self.csv_path = FileEdit(label="CSV file", mode="w", filter="*.csv", value=Path.home() / "measurements.csv")
        self.overwrite = CheckBox(value=False, text="overwrite")
        self.export_button = PushButton(text="Export CSV", enabled=False)
        self.export_button.changed.connect(self.export_csv)
        # map to 3D: points / paths / tracks drawn on the projection, labels onto the surface
        self.annotation_box = self._layer_box("points / paths / tracks", ("points", "shapes", "tracks"), optional=True)
        self.to3d_button = PushButton(text="Map to 3D (points, tracks) / 3D lengths (paths)")
        self.to3d_button.changed.connect(self.map_to_3d)
        self.surface_box = self._layer_box("surface (with UV)", ("surface",), optional=True)
        self.paint_button = PushButton(text="Labels → coloured surface")
        self.paint_button.changed.connect(self.labels_to_surface)
        self._busy_buttons = [self.measure_button]
        self.results = None
        self._measured_layer = None
        self.table = None
        self.table_dock = None
        self.extend(
            [
                self.labels_box,
                self.projection_box,
                self.intensity,
                self.measure_button,
                self.csv_path,
                self.overwrite,
                self.export_button,
                self.annotation_box,
                self.to3d_button,
                self.surface_box,
                self.paint_button,
                self._cancel,
                self._status,
            ]
        )

    def _labels_on_grid(self):
        """(labels layer, projection geometry, (H, W), the layer's 2D label plane)."""
        lab_layer = self.labels_box.value
        if lab_layer is None:
            raise InputError("labels: no Labels layer chosen")
        geom = layer_geometry(self.projection_box.value)
        hw = geom.shape if isinstance(geom, Projection) else geom.shape[1:]
        return lab_layer, geom, hw, _labels_plane(self.viewer, lab_layer, hw)

    def run(self, _=None):
        """Start the measurement in a worker (errors become notifications).

        On a movie layer with ``(T, H, W)`` labels every frame is measured with its own
        geometry (one table, a ``frame`` column)."""
        try:
            src = self.projection_box.value
            lab_layer = self.labels_box.value
            mlab = movie_labels(lab_layer, src) if src is not None else None
            if mlab is not None:
                return self._run(_measure_step, movie_source(src), mlab, bool(self.intensity.value),
                                 on_done=lambda df: self._show(df, lab_layer))
            lab_layer, geom, hw, labels = self._labels_on_grid()
            if labels.shape != tuple(hw):
                src = self.projection_box.value
                raise InputError(
                    f"labels: layer {lab_layer.name!r} has shape {labels.shape}; expected a 2D label image of "
                    f"{hw[0]} × {hw[1]} pixels, the grid of {src.name!r}: draw the cells on a Labels layer of that size "
                    f"placed on that projection (same scale and translate in the layer controls)"
                )
            src = self.projection_box.value
            if not (np.allclose(lab_layer.scale[-2:], src.scale[-2:]) and np.allclose(lab_layer.translate[-2:], src.translate[-2:])):
                show_info(
                    f"measure labels: {lab_layer.name!r} is not aligned with {src.name!r} in the viewer (scale/translate "
                    "differ); its pixel (row, col) is measured as the projection's pixel (row, col)"
                )
        except Exception as exc:
            self._fail(exc)
            return None

        def done(df):
            self._show(df, lab_layer)

        return self._run(_measure_step, geom, labels, bool(self.intensity.value), on_done=done)

    def _show(self, df, lab_layer):
        self.results = df
        self._measured_layer = lab_layer
        movie = "frame" in df.columns
        if not movie:  # a movie's labels repeat over frames: napari's features are per label value
            feats = df.copy()
            feats.insert(0, "index", df["label"].to_numpy())
            try:
                lab_layer.features = feats
            except Exception as exc:  # a layer whose data changed shape meanwhile: keep the table
                show_error(f"measure labels: could not set the layer's features: {exc}")
        self._fill_table(df)
        self.export_button.enabled = True
        where = f" over {df['frame'].nunique()} frames" if movie else ""
        self._status.value = f"{len(df)} labels measured{where}; total area {df['area_um2'].sum():.4g} µm²"

    def _fill_table(self, df):
        from magicgui.widgets import Table

        # numbers at 5 significant digits: the CSV export keeps full precision
        cols = {str(c): [f"{v:.5g}" if isinstance(v, (float, np.floating)) else str(v) for v in df[c].tolist()]
                for c in df.columns}
        if self.table is None:
            self.table = Table(value=cols)
            self.table.native.setObjectName("ntc_measurements_table")
            self.table.native.setMinimumHeight(220)
            self.table_dock = self.viewer.window.add_dock_widget(self.table, name="Measurements", area="right")
        else:
            self.table.value = cols
        self.table.native.resizeColumnsToContents()

    def export_csv(self, _=None):
        """Write the last measurement to the CSV path (atomic; refuses to overwrite unless ticked)."""
        try:
            if self.results is None:
                raise InputError("export: nothing measured yet (press Measure first)")
            path = write_csv_atomic(self.results, self.csv_path.value, overwrite=bool(self.overwrite.value))
        except Exception as exc:
            show_error(error_message(exc, "export CSV"))
            self._status.value = f"export failed: {exc}"[:200]
            return None
        show_info(f"measurements written to {path}")
        self._status.value = f"written: {path}"
        return path


    # -- 2D -> 3D ------------------------------------------------------------------------------
    def map_to_3d(self, _=None):
        """Points → 3D Points layer, Tracks → 3D Tracks layer, Shapes → ``length_um`` feature.

        Returns the new layer (points, tracks) or the lengths (paths); None on error.
        """
        try:
            src = self.projection_box.value
            geom = layer_geometry(src)
            ann = self.annotation_box.value
            if ann is None:
                raise InputError("map to 3D: no Points, Shapes or Tracks layer chosen")
            kind = layer_kind(ann)
            if kind in ("points", "tracks") and movie_frames(src) is not None:
                out = annotations_to_3d(ann, src)
                ok = np.all(np.isfinite(out[:, -3:]), axis=1)
                if not ok.any():
                    raise InputError(f"map to 3D: no point of {ann.name!r} lies on its frame's layout")
                meta = {"units": "frame, µm (Z, Y, X)"}
                if kind == "tracks":
                    layer = self.viewer.add_tracks(out[ok], name=f"{ann.name} 3D", metadata=meta)
                else:
                    layer = self.viewer.add_points(out[ok], name=f"{ann.name} 3D", size=2.0, face_color="yellow",
                                                   metadata=meta)
                self._status.value = (f"{int(ok.sum())} {'track ' if kind == 'tracks' else ''}points in 3D through "
                                      f"their frames' positions ({int((~ok).sum())} off the layout)")
                return layer
            if kind == "points":
                rc = layer_to_pixels(ann.data, ann, src)
                p3 = points_to_3d(geom, rc)
                ok = np.all(np.isfinite(p3), axis=1)
                if not ok.any():
                    raise InputError(f"map to 3D: no point of {ann.name!r} lies on the projection's layout")
                feats = {"row": rc[ok, 0], "col": rc[ok, 1]}
                layer = self.viewer.add_points(
                    p3[ok], name=f"{ann.name} 3D", size=2.0, face_color="yellow", features=feats,
                    metadata={"units": "µm (Z, Y, X)"},
                )
                self._status.value = f"{int(ok.sum())} points in 3D ({int((~ok).sum())} off the layout)"
                return layer
            if kind == "tracks":
                data = np.asarray(ann.data, float)
                tr = np.column_stack([data[:, 0], data[:, 1], layer_to_pixels(data, ann, src)])
                t3 = tracks_to_3d(geom if isinstance(geom, Projection) else geom, tr)
                ok = np.all(np.isfinite(t3), axis=1)
                if not ok.any():
                    raise InputError(f"map to 3D: no track point of {ann.name!r} lies on the projection's layout")
                layer = self.viewer.add_tracks(t3[ok], name=f"{ann.name} 3D", metadata={"units": "µm (Z, Y, X)"})
                self._status.value = f"{int(ok.sum())} track points in 3D"
                return layer
            # shapes: true 3D length of each path / polygon outline
            lengths = []
            for data, st in zip(ann.data, ann.shape_type):
                rc = layer_to_pixels(data, ann, src)
                closed = st in ("polygon", "rectangle", "ellipse")
                lengths.append(path_length_3d(geom, rc, closed=closed))
            feats = ann.features.copy() if len(ann.features.columns) else None
            import pandas as pd

            feats = pd.DataFrame(index=range(len(lengths))) if feats is None or len(feats) != len(lengths) else feats
            feats["length_um"] = lengths
            ann.features = feats
            self._status.value = "3D lengths (µm): " + ", ".join(f"{x:.4g}" for x in lengths[:8])
            return np.asarray(lengths)
        except Exception as exc:
            show_error(error_message(exc, "map to 3D"))
            self._status.value = f"map to 3D failed: {exc}"[:200]
            return None

    def labels_to_surface(self, _=None):
        """Add a Surface layer coloured by the label under each vertex (its UV pixel)."""
        try:
            lab_layer, geom, hw, labels = self._labels_on_grid()
            mesh = surface_to_mesh(self.surface_box.value, require_uv=True)
            import warnings

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                vals = labels_to_vertex_values(mesh, geom, labels)
            for w in caught:
                show_info(str(w.message))
            # a random permutation of the label values so that neighbours get distinct colours
            ids = np.unique(vals)
            perm = 1 + np.random.default_rng(0).permutation(len(ids)).astype(np.float64)
            col = perm[np.searchsorted(ids, vals)]
            col[vals == 0] = 0.0  # background: the colormap's low end
            layer = self.viewer.add_surface(
                (mesh.vertices, mesh.faces, col), name=f"{lab_layer.name} on surface", colormap="turbo",
                contrast_limits=(0.0, float(max(len(ids), 1))), metadata={"ntc_vertex_labels": vals},
            )
            self._status.value = f"{len(ids) - (0 in ids)} labels painted on {mesh.n_vertices} vertices"
            return layer
        except Exception as exc:
            show_error(error_message(exc, "labels to surface"))
            self._status.value = f"labels to surface failed: {exc}"[:200]
            return None


class DistortionWidget(_StepWidget):
    """Show the distortion of a projection: true µm² per pixel and angle distortion layers."""

    what = "distortion"

    def __init__(self, napari_viewer):
        super().__init__(napari_viewer)
        self.projection_box = self._layer_box("projection", ("image",), pred=_is_projection_source)
        self.button = PushButton(text="Show distortion")
        self.button.changed.connect(self.run)
        self._busy_buttons = [self.button]
        self._info = status_label("area factor: µm² of tissue per pixel; angle distortion: σ1/σ2 (1 = conformal)")
        # curvature of a surface, thickness between two (apical, basal): vertex colours, and maps
        # on the projection's grid (saved with the projection)
        self.surface_box = self._layer_box("surface", ("surface",), optional=True)
        self.radius = SpinBox(label="curvature fit rings", value=3, min=1, max=20)
        self.curvature_button = PushButton(text="Show curvature")
        self.curvature_button.changed.connect(self.show_curvature)
        self.outer_box = self._layer_box("thickness to surface", ("surface",), optional=True)
        self.thickness_button = PushButton(text="Show thickness")
        self.thickness_button.changed.connect(self.show_thickness)
        self._busy_buttons = [self.button, self.curvature_button, self.thickness_button]
        self.result = status_label()  # the last curvature / thickness in words
        self.extend([self.projection_box, self.button, self._info, self.surface_box, self.radius,
                     self.curvature_button, self.outer_box, self.thickness_button, self._cancel, self._status,
                     self.result])

    def _surface_and_projection(self):
        surf = self.surface_box.value
        if surf is None:
            raise InputError("surface: no Surface layer chosen")
        mesh = surface_to_mesh(surf)
        src = self.projection_box.value
        proj = projection_or_none(src) if src is not None else None
        return surf, mesh, proj if isinstance(proj, Projection) else None

    def _maps_done(self, proj, text):
        def done(tuples):
            add_layer_tuples(self.viewer, tuples)
            names = attach_maps(proj, tuples) if proj is not None else []
            saved = f"; saved with the projection (Save step): {', '.join(names)}" if names else ""
            self.result.value = text(tuples) + saved
        return done

    def show_curvature(self, _=None):
        """Mean curvature as vertex colours; every field as a map on the chosen projection."""
        try:
            surf, mesh, proj = self._surface_and_projection()
        except Exception as exc:
            self._fail(exc)
            return None

        def text(tuples):
            k = tuples[0][1]["metadata"]["ntc_curvature"]["mean"]
            return f"mean curvature: median {np.nanmedian(k):.4g} 1/µm (5-95%: {np.nanpercentile(k, 5):.3g} to " \
                   f"{np.nanpercentile(k, 95):.3g})"

        # a rerun (other fit rings) makes new layers ("<surface> 2 mean curvature"): never a silent replacement
        name = new_base_name(self.viewer, surf.name,
                             ["mean curvature", *(f"curvature {f} map" for f in CURVATURE_FIELDS)])
        return self._run(curvature_step, mesh, radius=int(self.radius.value), projection=proj, name=name,
                         on_done=self._maps_done(proj, text), what="curvature")

    def show_thickness(self, _=None):
        """Distance from the surface to the second one (e.g. apical to basal), µm."""
        try:
            surf, mesh, proj = self._surface_and_projection()
            if self.outer_box.value is None:
                raise InputError("thickness to surface: no second Surface layer chosen")
            outer = surface_to_mesh(self.outer_box.value)
        except Exception as exc:
            self._fail(exc)
            return None

        def text(tuples):
            d = tuples[0][1]["metadata"]["ntc_thickness"]
            return f"thickness: median {np.nanmedian(d):.3g} µm (5-95%: {np.nanpercentile(d, 5):.3g} to " \
                   f"{np.nanpercentile(d, 95):.3g} µm)"

        name = new_base_name(self.viewer, surf.name, ["thickness", "thickness map"])
        return self._run(thickness_step, mesh, outer, projection=proj, name=name,
                         outer_name=self.outer_box.value.name, on_done=self._maps_done(proj, text), what="thickness")

    def run(self, _=None):
        try:
            src = self.projection_box.value
            geom = layer_geometry(src)
        except Exception as exc:
            self._fail(exc)
            return None
        # overlay on the projection: the (H, W) plane takes the last two axes' scale/translate
        scale = tuple(np.asarray(src.scale)[-2:])
        translate = tuple(np.asarray(src.translate)[-2:])
        base = src.name.rsplit(" ", 1)[0] if isinstance(geom, Projection) else src.name
        base = new_base_name(self.viewer, base, ["area factor (µm²/px)", "angle distortion"])

        def done(result):
            a, c = result
            fin = a[np.isfinite(a)]
            cf = c[np.isfinite(c)]
            lim_a = (float(np.percentile(fin, 0.5)), float(np.percentile(fin, 99.5))) if fin.size else (0.0, 1.0)
            lim_c = (1.0, float(max(np.percentile(cf, 99.5), 1.0 + 1e-6))) if cf.size else (1.0, 2.0)
            if lim_a[1] <= lim_a[0]:
                lim_a = (lim_a[0], lim_a[0] + 1e-9 + abs(lim_a[0]) * 1e-6)
            tuples = [
                (
                    a.astype(np.float32),
                    dict(name=f"{base} area factor (µm²/px)", colormap="viridis", scale=scale,
                         translate=translate, contrast_limits=lim_a,
                         metadata={"ntc_distortion": "area_factor", "units": "µm² per pixel"}),
                    "image",
                ),
                (
                    c.astype(np.float32),
                    dict(name=f"{base} angle distortion", colormap="magma", scale=scale,
                         translate=translate, contrast_limits=lim_c, visible=False,
                         metadata={"ntc_distortion": "angle_distortion", "units": "σ1/σ2"}),
                    "image",
                ),
            ]
            add_layer_tuples(self.viewer, tuples)
            self._status.value = f"total area {np.nansum(a):.5g} µm² over {fin.size} pixels"

        return self._run(_distortion_step, geom, on_done=done)
