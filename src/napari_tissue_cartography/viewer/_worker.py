"""Running a pipeline step off the GUI thread: progress, cancel, errors as notifications.

Every step of the plugin is a *generator function* that yields short progress messages
(strings) between its stages and returns layer data tuples. :func:`drain` runs one to the end
(scripted sessions, tests); :func:`start_step` runs one in a napari ``thread_worker`` with a
progress bar in the activity dock and

* adds the returned layers only when the step completed (a cancelled or failed step leaves
  nothing half-made: layers are added on the GUI thread after the generator returned);
* cancels at the next yield (``worker.quit()``);
* reports a failure with :func:`napari.utils.notifications.show_error` (the message only,
  never a traceback dialog) and keeps the viewer alive;
* shows every warning the step raised (``warnings.warn`` in the worker thread, relayed by the
  worker's ``warned`` signal) with :func:`napari.utils.notifications.show_warning` and in the
  widget's status line; warnings raised while the layers are added on the GUI thread too;
* a Cancel is honoured at every stage: before the next yield (the generator stops), and
  after the last one ("making layers": the result is dropped, nothing is added);
* drops progress messages that reach the GUI thread after the step ended (returned, failed
  or cancelled), so the final status ("done", "cancelled", the error) is the last one shown.
"""

from __future__ import annotations

import logging
import re
import traceback
import warnings
from collections.abc import Callable, Generator

from napari.qt.threading import thread_worker
from napari.utils.notifications import show_error, show_info, show_warning

from ..errors import TissueCartographyError

__all__ = ["drain", "run_step", "start_step", "error_message", "warning_message", "StepFailed"]

log = logging.getLogger(__name__)


class StepFailed:
    """Returned (not raised) by a worker whose step raised; carries the exception."""

    def __init__(self, exc: BaseException, tb: str):
        self.exc = exc
        self.tb = tb


def drain(gen: Generator):
    """Run a step generator to the end (ignoring its progress messages); return its value."""
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value


#: library advice in Python terms → the same advice in the widgets' terms (every "pass x=" hint
#: the library gives; tests/napari/test_widgets.py checks that none is left in Python words)
_GUI_WORDS = (
    (re.compile(r"\(?pass spacing=\(z, y, x\) in µm to set it\)?"),
     "(tick 'override spacing' in Load volume to set it)"),
    (re.compile(r"pass resume=True to go on with it or overwrite=True"),
     "tick 'overwrite' to replace it, or choose another output folder"),
    (re.compile(r"pass overwrite=True to replace it"), "tick 'overwrite' to replace it"),
    (re.compile(r"pass overwrite=True"), "tick 'overwrite'"),
    (re.compile(r"unless overwrite=True"), "unless 'overwrite' is ticked"),
    (re.compile(r"pass axes= to name it \(T, Z, C, Y, X or S\)"),
     "save it as an ImageJ or OME tif that names its axes (T, Z, C, Y, X)"),
    (re.compile(r"pass axes= \((?:a string such as|e\.g\.)[^)]*\)"), "choose the channel axis in Load volume"),
    (re.compile(r"pass axes=[^;)]*"), "choose the channel axis in Load volume"),
    (re.compile(r"pass t= \(0 to (\d+)\) to choose one"), r"it opens as a time-lapse (frames 0 to \1)"),
    (re.compile(r"pass dataset= one of "), "Load volume reads files with a single image dataset; found "),
    (re.compile(r"pass split_labels=False to read it as one channel"), "it is read as one layer per label"),
    (re.compile(r"\(pass mask=None to march everywhere\)"), "(the segmentation is empty: try another threshold)"),
    (re.compile(r"pass mesh= \(the mesh that made the projection\) for the exact per-face Jacobian, or use"),
     "use"),
    (re.compile(r"pass out= \(a memory-mapped array\) or a region="), "predict a smaller region"),
    (re.compile(r"fix it with ntc\.mesh\.orient_consistently \(or ntc\.orient_outward\) first"),
     "re-orient its faces coherently (MeshLab: Filters ▸ Normals ▸ Re-Orient all faces coherently; "
     "Blender: Mesh ▸ Normals ▸ Recalculate Outside) and open it again, or mesh the volume again"),
    # a hint without its own wording above: its option's name, without Python syntax
    (re.compile(r"\bpass (\w+)=\S*"), r"set '\1'"),
)


def gui_words(text: str) -> str:
    """A library message reworded for the GUI (no Python keyword arguments)."""
    for pat, rep in _GUI_WORDS:
        text = pat.sub(rep, text)
    return text


def warning_message(message) -> str:
    """The text of a warning (a ``Warning`` instance or a string), in GUI words."""
    text = str(message.args[0]) if isinstance(message, Warning) and message.args else str(message)
    return gui_words(text.strip())


def run_step(gen: Generator, notify: bool = True) -> tuple:
    """Run a step generator to the end on this thread, recording its warnings.

    Returns ``(value, warnings)``, the messages in order, each once. With ``notify`` each
    message (in GUI words, :func:`gui_words`) is shown as a napari warning notification (a scripted session sees them in the
    viewer even without ``napari.run()``; they are in ``notification_manager.records``).
    """
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        value = drain(gen)
    msgs: list[str] = []
    for w in rec:
        m = str(w.message).strip()
        if issubclass(w.category, DeprecationWarning) or m in msgs:
            continue
        msgs.append(m)
    if notify:
        for m in msgs:
            show_warning(gui_words(m))
    return value, msgs


def error_message(exc: BaseException, what: str = "") -> str:
    """A one-line message for a notification: the library error's text, or type and text otherwise."""
    prefix = f"{what} failed: " if what else ""
    if isinstance(exc, (TissueCartographyError, ValueError, OSError)):
        return prefix + gui_words(str(exc))
    return prefix + f"{type(exc).__name__}: {exc}"


def log_failure(what: str, exc: BaseException, tb: str) -> None:
    """Log a failed step: the library's expected errors briefly, anything else (a bug) with its
    traceback at error level, so that the notification the user sees is backed by a report."""
    from ..errors import EXPECTED_ERRORS

    if isinstance(exc, EXPECTED_ERRORS):
        log.info("%s failed:\n%s", what, tb)
    else:
        log.error("%s failed with an unexpected error (a bug: please report it):\n%s", what, tb)


def _guarded(step: Callable[..., Generator], args, kwargs):
    """Wrap a step generator so that an exception becomes a returned StepFailed."""
    try:
        result = yield from step(*args, **kwargs)
    except Exception as exc:  # reported as a notification on the GUI thread
        return StepFailed(exc, traceback.format_exc())
    return result


def start_step(
    step: Callable[..., Generator],
    *args,
    on_done: Callable,
    what: str,
    total: int = 0,
    on_finish: Callable | None = None,
    on_message: Callable[[str], None] | None = None,
    on_error: Callable[[BaseException], None] | None = None,
    on_cancel: Callable[[], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
    notify_error: Callable[[str], None] | None = None,
    **kwargs,
):
    """Start ``step(*args, **kwargs)`` in a thread worker and return the (started) worker.

    Parameters
    ----------
    step : generator function
        Yields progress messages (str), returns the result passed to ``on_done``.
    on_done : callable(result)
        Called on the GUI thread when the step completed (not when cancelled or failed).
    what : str
        Name of the step, shown in the activity dock and in error messages.
    total : int
        Number of yields expected (0: an indeterminate progress bar).
    on_finish : callable(), optional
        Called on the GUI thread at the end in every case (re-enable buttons, ...).
    on_message : callable(str), optional
        Called with each progress message.
    on_error : callable(exception), optional
        Called after the error notification.
    on_cancel : callable(), optional
        Called on the GUI thread when the step was cancelled (after the notification).
    on_warning : callable(str), optional
        Called with each warning message, after its notification.
    notify_error : callable(str), optional
        Shows the one-line error message; default
        :func:`napari.utils.notifications.show_error` (a widget may drop repeats).

    Progress messages (``on_message``, the activity dock) that arrive after the step returned,
    failed or was cancelled are dropped: the final status is always the last one shown.
    """
    progress = {"total": int(total), "desc": what} if total else {"desc": what}
    worker = thread_worker(_guarded, progress=progress, start_thread=False)(step, args, kwargs)

    notify = show_error if notify_error is None else notify_error
    ended = [False]  # set on the GUI thread when the step returned / was cancelled / finished
    seen: list[str] = []  # warnings shown, each once per run

    def _warn(message, category=UserWarning):
        if isinstance(category, type) and issubclass(category, DeprecationWarning):
            return  # library noise, not about the user's data
        m = warning_message(message)
        if not m or m in seen:
            return
        seen.append(m)
        show_warning(m)
        if on_warning is not None:
            on_warning(m)

    def _warned(args):
        # superqt relays a warning raised in the worker thread with showwarning's arguments
        _warn(args[0], args[1] if len(args) > 1 else UserWarning)

    cancelled_once = [False]

    def _cancelled():
        if cancelled_once[0]:
            return
        cancelled_once[0] = True
        ended[0] = True
        show_info(f"{what} cancelled; nothing was added")
        if on_cancel is not None:
            on_cancel()

    def _returned(result):
        if getattr(worker, "abort_requested", False):
            # Cancel pressed after the last stage ("making layers"): drop the result
            _cancelled()
            return
        ended[0] = True
        if isinstance(result, StepFailed):
            log_failure(what, result.exc, result.tb)
            notify(error_message(result.exc, what))
            if on_error is not None:
                on_error(result.exc)
            return
        try:
            with warnings.catch_warnings(record=True) as rec:
                warnings.simplefilter("always")
                on_done(result)
            for w in rec:
                _warn(w.message, w.category)
        except Exception as exc:  # adding layers failed: same treatment as a failed step
            log_failure(f"{what} (adding layers)", exc, traceback.format_exc())
            notify(error_message(exc, what))
            if on_error is not None:
                on_error(exc)

    def _yielded(msg):
        if ended[0]:
            return  # a late progress message must not overwrite the final status
        pbar = getattr(worker, "pbar", None)
        if isinstance(msg, str):
            if pbar is not None:
                pbar.set_description(f"{what}: {msg}")
            if on_message is not None:
                on_message(msg)

    worker.returned.connect(_returned)
    worker.yielded.connect(_yielded)
    if hasattr(worker, "warned"):
        worker.warned.connect(_warned)

    def _finished():
        if not ended[0] and getattr(worker, "abort_requested", False):
            # cancelled during the last stage: superqt emits neither returned nor aborted
            _cancelled()
        ended[0] = True
        if on_finish is not None:
            on_finish()

    worker.aborted.connect(_cancelled)
    worker.finished.connect(_finished)
    worker.start()
    return worker
