"""mkdocs hook (mkdocs.yml ``hooks:``): the command-line reference from the parser itself.

``docs/cli.md`` holds the marker ``<!-- ntc-help -->``; the build replaces it with the
``--help`` text of ``ntc`` and of every subcommand, so the page cannot drift from ``cli.py``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

MARKER = "<!-- ntc-help -->"
SRC = Path(__file__).resolve().parents[1] / "src"


def cli_help() -> str:
    """Markdown: one section per ``ntc`` command with its ``--help`` text."""
    if str(SRC) not in sys.path:
        sys.path.insert(0, str(SRC))
    os.environ["COLUMNS"] = "96"  # argparse wraps at the terminal width: make it fixed
    from napari_tissue_cartography.cli import build_parser

    parser = build_parser()
    parser.prog = "ntc"
    out = ["### ntc", "", "```text", parser.format_help().rstrip(), "```", ""]
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        out += [f"### ntc {name}", "", "```text", p.format_help().rstrip(), "```", ""]
    return "\n".join(out)


def on_page_markdown(markdown, page, config, files):
    if MARKER in markdown:
        return markdown.replace(MARKER, cli_help())
    return markdown
