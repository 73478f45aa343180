"""The documentation site: the API reference shows every public name, the nav lists every page.

The site itself is built by ``mkdocs build --strict`` in .ci/run (warnings are errors: broken
links, anchors, docstrings griffe cannot parse); these checks need no mkdocs.
"""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

import pytest

from _shared import REPO

DOCS = REPO / "docs"
PKG = REPO / "src" / "napari_tissue_cartography"
DIRECTIVE = re.compile(r"^::: (napari_tissue_cartography(?:\.\w+)*)\s*$", re.M)


def _api_directives() -> set[str]:
    out = set()
    for page in sorted((DOCS / "api").glob("*.md")) + [DOCS / "cli.md"]:
        out.update(DIRECTIVE.findall(page.read_text(encoding="utf-8")))
    return out


def _all_of(path: Path) -> list[str]:
    """The names in a module's ``__all__`` list, read from the source (no import)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets):
            return list(ast.literal_eval(node.value))
    raise AssertionError(f"{path}: no __all__")


def test_every_top_level_name_is_in_the_api_reference():
    names = _all_of(PKG / "__init__.pyi")
    assert len(names) > 100  # the stub is the public API: a parse that finds nothing must fail
    shown = _api_directives()
    missing = [n for n in names if f"napari_tissue_cartography.{n}" not in shown]
    assert not missing, f"public names missing from docs/api/*.md: {missing}"


def test_every_viewer_name_is_in_the_api_reference():
    names = _all_of(PKG / "viewer" / "__init__.py")
    assert "project_to_layers" in names
    shown = _api_directives()
    missing = [n for n in names if f"napari_tissue_cartography.viewer.{n}" not in shown]
    assert not missing, f"viewer API names missing from docs/api/viewer.md: {missing}"


def test_errors_and_cli_are_in_the_reference():
    shown = _api_directives()
    for n in _all_of(PKG / "errors.py"):
        assert f"napari_tissue_cartography.{n}" in shown or f"napari_tissue_cartography.errors.{n}" in shown, n
    for n in _all_of(PKG / "cli.py"):
        assert f"napari_tissue_cartography.cli.{n}" in shown, n


def test_every_directive_names_a_public_object():
    """A ``:::`` line for a name that no longer exists would only fail at build time."""
    public = set(_all_of(PKG / "__init__.pyi"))
    viewer = set(_all_of(PKG / "viewer" / "__init__.py"))
    for target in _api_directives():
        parts = target.split(".")[1:]
        if parts[:1] == ["viewer"] and len(parts) == 2:
            assert parts[1] in viewer, target
        elif len(parts) == 1:
            assert parts[0] in public or parts[0] == "errors", target
        else:
            assert parts[0] in ("errors", "cli"), target


def test_cli_page_documents_every_command():
    pytest.importorskip("lazy_loader")
    import sys

    sys.path.insert(0, str(REPO / "scripts"))
    try:
        from mkdocs_hooks import MARKER, cli_help
    finally:
        sys.path.remove(str(REPO / "scripts"))
    from napari_tissue_cartography.cli import build_parser

    assert MARKER in (DOCS / "cli.md").read_text(encoding="utf-8")
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = cli_help()
    for name in sub.choices:
        assert f"### ntc {name}\n" in text and f"usage: ntc {name}" in text, name
        assert f"`ntc {name}`" in (DOCS / "cli.md").read_text(encoding="utf-8"), name


def test_nav_lists_every_page_and_every_page_exists():
    yml = (REPO / "mkdocs.yml").read_text(encoding="utf-8")
    nav = yml[yml.index("\nnav:"):]
    listed = set(re.findall(r"([\w/.-]+\.md)\s*$", nav, re.M))
    for page in listed:
        assert (DOCS / page).is_file(), f"mkdocs.yml nav: docs/{page} does not exist"
    on_disk = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert on_disk - listed == set(), f"pages not in the nav: {sorted(on_disk - listed)}"


def test_every_image_in_the_docs_exists():
    for page in DOCS.rglob("*.md"):
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+\.png)\)", page.read_text(encoding="utf-8")):
            assert (page.parent / target).resolve().is_file(), f"{page.relative_to(REPO)}: {target}"


def test_every_docs_figure_is_made_by_a_script():
    """No figure in the docs that a script does not make (examples, scripts, GUI tests)."""
    sources = [p.read_text(encoding="utf-8") for d in ("examples", "scripts", "tests")
               for p in (REPO / d).rglob("*.py")]
    orphans = []
    for png in sorted((DOCS / "images").glob("*.png")):
        # scripts name a picture by its file name or, like make_screenshots.py's shot(), its stem
        made = re.compile(rf'["/]{re.escape(png.name)}"|"{re.escape(png.stem)}"')
        if not any(made.search(s) for s in sources):
            orphans.append(png.name)
    assert not orphans, f"docs/images without a script that makes them: {orphans}"
