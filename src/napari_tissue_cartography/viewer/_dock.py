"""The "Tissue cartography" dock: every stage in one dock, in pipeline order.

The stages (the same widgets as the single ones in Plugins ▸ Tissue Cartography) are the
pages of a tool box, one open at a time; each page scrolls, so the dock never makes the
window taller than the screen, and status lines wrap, so it never makes it wider.
"""

from __future__ import annotations

from magicgui.widgets import Container, PushButton
from qtpy.QtWidgets import QScrollArea, QSizePolicy, QToolBox, QVBoxLayout, QWidget

__all__ = ["TissueCartographyWidget", "STAGES", "step_widgets"]

#: (page title, attribute, factory path) in pipeline order
STAGES = (
    ("1 Load volume", "load", "._load_widget:LoadWidget"),
    ("2 Segment (pixel classifier)", "classifier", "._classifier_widget:ClassifierWidget"),
    ("3 Segment and mesh", "mesh", "._mesh_widget:MeshWidget"),
    ("4 UV map", "uv", "._uv_widget:UVWidget"),
    ("5 Project", "project", "._project_widget:ProjectWidget"),
    ("6 Vertex shading", "shading", "._shading_widget:ShadingWidget"),
    ("7 Save", "save", "._save_widget:SaveWidget"),
    ("8 Time-lapse", "timelapse", "._timelapse_widget:TimelapseWidget"),
    ("9 Align and transfer (meshes)", "transfer", "._transfer_widget:TransferWidget"),
    ("10 Measure", "measure", "._measure_widget:MeasureWidget"),
    ("11 Distortion", "distortion", "._measure_widget:DistortionWidget"),
    ("12 Tissue flow", "flow", "._flow_widget:FlowWidget"),
)


def _factory(path: str):
    import importlib

    mod, name = path.split(":")
    return getattr(importlib.import_module(mod, __package__), name)


def step_widgets():
    """Every stage widget class by name (``.LoadWidget``, ``.MeshWidget``, ...), for scripts and tests."""
    from types import SimpleNamespace

    return SimpleNamespace(**{path.split(":")[1]: _factory(path) for _, _, path in STAGES})


class TissueCartographyWidget(QWidget):
    """One dock holding every stage widget (pages of a tool box, in pipeline order).

    The stage widgets are attributes (``load``, ``classifier``, ``mesh``, ``uv``, ``project``, ``shading``,
    ``save``, ``timelapse``, ``transfer``, ``measure``, ``distortion``, ``flow``); :meth:`show_stage` opens a page.
    """

    def __init__(self, napari_viewer):
        super().__init__()
        from ._base import show_volumes

        self.viewer = napari_viewer
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        self.toolbox = QToolBox()
        self.toolbox.setSizePolicy(QSizePolicy.Preferred, QSizePolicy.Ignored)
        self.toolbox.setMinimumHeight(200)
        self.toolbox.setMinimumWidth(300)
        self.toolbox.setMaximumWidth(460)
        self.stages = {}
        for title, attr, path in STAGES:
            w = _factory(path)(napari_viewer)
            setattr(self, attr, w)
            self.stages[attr] = w
            scroll = QScrollArea()
            scroll.setWidgetResizable(True)
            scroll.setWidget(w.native)
            scroll.setSizePolicy(QSizePolicy.Preferred, QSizePolicy.Ignored)
            self.toolbox.addItem(scroll, title)
        lay.addWidget(self.toolbox)
        self.show_volumes_button = PushButton(text="Show volumes again")
        self.show_volumes_button.changed.connect(lambda _=None: show_volumes(self.viewer))
        bottom = Container(widgets=[self.show_volumes_button], labels=False)
        lay.addWidget(bottom.native)
        self._bottom = bottom

    def show_stage(self, attr: str):
        """Open the page of stage ``attr`` ("load", "mesh", ...); returns its widget."""
        keys = [a for _, a, _ in STAGES]
        self.toolbox.setCurrentIndex(keys.index(attr))
        return self.stages[attr]
