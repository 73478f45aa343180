"""Every example under examples/ runs and writes the figure the docs show (docs/gallery.md).

Each runs in its own process, as a user runs it, with ``--out`` a temporary folder. The
examples that need the btc reference data skip without it (exit 0, "skipped: ...") and fail
under ``CI=true``, as the tests do.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from _shared import REPO, in_ci, shared_data_dir

EXAMPLES = sorted(p for p in (REPO / "examples").glob("*.py") if not p.name.startswith("_"))
SAVED = re.compile(r'save\(fig, args, "([\w.-]+\.png)"')


def _figure(script) -> str:
    names = SAVED.findall(script.read_text(encoding="utf-8"))
    assert len(names) == 1, f"{script.name}: expected one save(fig, args, NAME) call, found {names}"
    return names[0]


def test_every_example_is_in_the_gallery():
    assert len(EXAMPLES) >= 6
    gallery = (REPO / "docs" / "gallery.md").read_text(encoding="utf-8")
    for script in EXAMPLES:
        fig = _figure(script)
        assert f'--8<-- "examples/{script.name}"' in gallery, f"{script.name}: code not in docs/gallery.md"
        assert f"images/{fig}" in gallery, f"{fig}: figure not in docs/gallery.md"
        assert (REPO / "docs" / "images" / fig).is_file(), f"docs/images/{fig}: run {script.name} to make it"


@pytest.mark.slow
@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_writes_its_figure(script, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", NTC_SHARED_DATA=str(shared_data_dir()))
    res = subprocess.run([sys.executable, str(script), "--out", str(tmp_path)], capture_output=True, text=True,
                         cwd=tmp_path, env=env, timeout=600)
    if res.returncode == 0 and "skipped:" in res.stderr and not in_ci():
        pytest.skip(res.stderr.strip().splitlines()[0])
    assert res.returncode == 0, f"{script.name} failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    fig = tmp_path / _figure(script)
    assert fig.is_file(), f"{script.name} did not write {fig.name}:\n{res.stdout[-2000:]}"
    from PIL import Image

    with Image.open(fig) as im:
        w, h = im.size
        assert w > 400 and h > 200, (w, h)
        # a figure, not a blank page: many distinct colours
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or []) > 100
    assert f"wrote {fig}" in res.stdout
