"""GUI test helpers: wait for a widget's worker, collect error notifications."""

from __future__ import annotations

import pytest


@pytest.fixture
def errors(monkeypatch):
    """Messages of the error notifications shown while the test runs."""
    from napari.utils.notifications import notification_manager

    start = len(notification_manager.records)

    class _Errors:
        def __call__(self):
            return [r.message for r in notification_manager.records[start:]
                    if str(getattr(r.severity, "value", r.severity)) == "error"]

    return _Errors()


@pytest.fixture
def wait_widget(qtbot):
    """``wait_widget(w)``: block until the step the widget ``w`` started has finished."""

    def _wait(widget, timeout=60_000):
        qtbot.waitUntil(lambda: widget.worker is None, timeout=timeout)

    return _wait
