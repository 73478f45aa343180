"""Session files: atomic, refuse to overwrite, read back and checked."""

from __future__ import annotations

import json

import pytest

from napari_tissue_cartography.errors import InputError, OutputExistsError
from napari_tissue_cartography.io.session import SESSION_FORMAT, read_session, write_session

STEPS = [
    {"step": "load_volume", "name": "membrane", "path": "embryo.tif", "spacing": [1.0, 0.5, 0.5]},
    {"step": "mesh_volume", "input": "membrane", "name": "membrane surface", "recipe": {"sigma": 2.0}},
]


def test_round_trip(tmp_path):
    p = write_session({"steps": STEPS, "files": ["a.obj"]}, tmp_path / "s.json")
    rec = read_session(p)
    assert rec["format"] == SESSION_FORMAT and rec["format_version"] == 1
    assert rec["steps"] == STEPS and rec["files"] == ["a.obj"]
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind


def test_no_overwrite_and_nothing_written_on_failure(tmp_path):
    p = tmp_path / "s.json"
    p.write_text("keep")
    with pytest.raises(OutputExistsError):
        write_session({"steps": STEPS}, p)
    assert p.read_text() == "keep"
    with pytest.raises(InputError, match="steps\\[0\\]"):
        write_session({"steps": [{"step": "dance"}]}, tmp_path / "t.json")
    with pytest.raises(InputError, match="JSON"):
        write_session({"steps": STEPS, "x": float("nan")}, tmp_path / "u.json")
    assert not (tmp_path / "t.json").exists() and not (tmp_path / "u.json").exists()
    write_session({"steps": STEPS}, p, overwrite=True)
    assert read_session(p)["steps"] == STEPS


@pytest.mark.parametrize(
    "text, match",
    [
        ("{not json", "not valid JSON"),
        (json.dumps({"format": "other"}), "not a session file"),
        (json.dumps({"format": SESSION_FORMAT, "format_version": 99, "steps": []}), "newer"),
        (json.dumps({"format": SESSION_FORMAT, "format_version": 1, "steps": {}}), "'steps' must be a list"),
        (json.dumps({"format": SESSION_FORMAT, "format_version": 1, "steps": [{"name": "x"}]}), "steps\\[0\\]"),
    ],
)
def test_bad_session_files(tmp_path, text, match):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        read_session(p)
