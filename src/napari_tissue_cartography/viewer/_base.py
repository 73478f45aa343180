"""The shared base of the step widgets: :class:`_StepWidget` and the layer-naming helpers.

Each widget is a thin magicgui :class:`~magicgui.widgets.Container`: it reads its inputs from
the chosen layers on the GUI thread, runs the matching step of :mod:`._steps` (with keywords) in a thread
worker (progress in the activity dock, a Cancel button) and adds the returned layers only when
the step completed. Bad input becomes an error notification; the viewer stays alive and
nothing half-made is added.
"""

from __future__ import annotations

from magicgui.widgets import (
    ComboBox,
    Container,
    Label,
    PushButton,
)
from napari.utils.notifications import show_error, show_info, show_warning

from ._layers import (
    PROJECTION_KEY,
    add_layer_tuples,
    layer_kind,
)
from ._worker import error_message, start_step


def status_label(value: str = "") -> Label:
    """A status line that wraps (a long message never widens the dock)."""
    lab = Label(value=value)
    lab.native.setWordWrap(True)
    try:
        from qtpy.QtWidgets import QSizePolicy

        lab.native.setSizePolicy(QSizePolicy.Ignored, QSizePolicy.Preferred)
        lab.native.setMinimumWidth(50)
    except ImportError:  # pragma: no cover
        pass
    return lab


def new_name(viewer, name: str) -> str:
    """``name``, or ``"name 2"``, ``"name 3"``, ... when a layer has it: a step never silently
    replaces the user's earlier result."""
    if name not in viewer.layers:
        return name
    k = 2
    while f"{name} {k}" in viewer.layers:
        k += 1
    return f"{name} {k}"


def new_base_name(viewer, base: str, suffixes) -> str:
    """``base``, or ``"base 2"``, ``"base 3"``, ...: the first for which no layer is named
    ``"<base> <suffix>"`` for any of ``suffixes`` (a step that makes several layers, e.g. one
    per channel, never replaces another run's layers)."""
    suffixes = list(suffixes)

    def taken(b):
        return any(f"{b} {x}" in viewer.layers for x in suffixes)

    if not taken(base):
        return base
    k = 2
    while taken(f"{base} {k}"):
        k += 1
    return f"{base} {k}"


#: the volumes hidden so that 3D results show (per viewer): restored by :func:`show_volumes`
_HIDDEN: dict[int, list] = {}


def _is_volume(lay) -> bool:
    meta = lay.metadata or {}
    return layer_kind(lay) == "image" and PROJECTION_KEY not in meta and getattr(lay, "ndim", 0) >= 3


def hide_volumes(viewer, widget=None) -> list[str]:
    """Hide the volume layers (additive volumes cover surfaces, seams and textures in 3D);
    a notification says how to show them again. Returns the names hidden."""
    hidden = [lay for lay in viewer.layers if _is_volume(lay) and lay.visible]
    if not hidden:
        return []
    for lay in hidden:
        lay.visible = False
    _HIDDEN.setdefault(id(viewer), []).extend(lay.name for lay in hidden)
    names = [lay.name for lay in hidden]
    show_info(f"volumes hidden so that the result shows in 3D: {', '.join(names)} "
              "(tick them in the layer list, or press 'Show volumes again')")
    return names


def show_volumes(viewer) -> list[str]:
    """Show the volumes :func:`hide_volumes` hid again. Returns their names."""
    names = [n for n in _HIDDEN.pop(id(viewer), []) if n in viewer.layers]
    for n in names:
        viewer.layers[n].visible = True
    return names


class _StepWidget(Container):
    """Shared plumbing: layer choices that follow the viewer, a worker, Cancel, a status line."""

    #: name of the step for the activity dock and messages
    what = "step"

    def __init__(self, napari_viewer, **kwargs):
        super().__init__(**kwargs)
        self.viewer = napari_viewer
        self.worker = None
        self._status = status_label()
        self.warnings: list[str] = []  # the warnings of the last run (also notified)
        self._cancel = PushButton(text="Cancel", enabled=False)
        self._cancel.changed.connect(self.cancel)
        ev = self.viewer.layers.events
        for name in ("inserted", "removed", "moved", "reordered"):
            if hasattr(ev, name):
                getattr(ev, name).connect(self._layers_changed)
        self._busy_buttons: list[PushButton] = []

    # layers --------------------------------------------------------------------------------
    def _layer_box(self, label: str, kinds: tuple[str, ...], optional: bool = False, pred=None) -> ComboBox:
        def choices(_w=None):
            out = []
            for lay in self.viewer.layers:
                if layer_kind(lay) in kinds and (pred is None or pred(lay)):
                    out.append((lay.name, lay))
            return out

        return ComboBox(label=label, choices=choices, nullable=optional)

    def _layers_changed(self, event=None):
        try:
            self.reset_choices()
        except RuntimeError:  # widget already deleted (viewer closing)
            pass

    # running ---------------------------------------------------------------------------------
    def _set_busy(self, busy: bool):
        for b in self._busy_buttons:
            b.enabled = not busy
        self._cancel.enabled = busy

    def _show_error(self, msg: str):
        """Show an error notification (a widget may override it to drop repeats)."""
        show_error(msg)

    def _fail(self, exc: BaseException):
        """Report bad input found on the GUI thread (before a worker starts); a bug is logged
        with its traceback as well."""
        import traceback

        from ._worker import log_failure

        log_failure(self.what, exc, "".join(traceback.format_exception(exc)))
        self._show_error(error_message(exc, self.what))
        self._status.value = f"failed: {exc}"[:300]

    def _warn(self, msg: str):
        """A warning found on the GUI thread: a notification and a status line."""
        show_warning(msg)
        self._status.value = f"warning: {msg}"[:300]

    def _run(self, step, *args, on_done, total: int = 0, what: str | None = None, **kwargs):
        what = what or self.what
        self._set_busy(True)
        self._status.value = f"{what}…"
        self.warnings = []

        ended = [False]  # the final status is shown: later progress messages are dropped
        self._ended = ended

        def final(text):
            ended[0] = True
            if self.warnings:
                text += "\n" + "\n".join(f"warning: {m}" for m in self.warnings[:4])
            self._status.value = text[:600]

        def warned(msg):
            self.warnings.append(msg)
            if not ended[0]:
                self._status.value = f"{what}: warning: {msg}"[:300]

        def done(result):
            on_done(result)
            final(f"{what}: done")

        def finish():
            ended[0] = True
            if self.worker is worker:
                self._set_busy(False)
                self.worker = None

        def message(msg):
            if not ended[0] and self.worker is worker:
                self._status.value = f"{what}: {msg}"

        def errored(exc):
            final(f"{what} failed: {exc}"[:200])

        def cancelled():
            final(f"{what}: cancelled; nothing was added")

        worker = start_step(step, *args, on_done=done, what=what, total=total, on_finish=finish,
                            on_message=message, on_error=errored, on_cancel=cancelled, on_warning=warned,
                            notify_error=self._show_error, **kwargs)
        self.worker = worker
        return worker

    def _add(self, tuples):
        return add_layer_tuples(self.viewer, tuples)

    def cancel(self, _=None):
        """Stop the running step at its next stage; nothing it made is added."""
        if self.worker is not None:
            self.worker.quit()
            if not getattr(self, "_ended", [True])[0]:
                self._status.value = f"{self.what}: cancelling…"


# -- load ---------------------------------------------------------------------------------


