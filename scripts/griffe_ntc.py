"""Griffe extension for the docs build (mkdocs.yml): docstrings that share a parameter block.

``transfer/_api.py`` writes the parameters of ``transfer_uv`` and ``transfer_with_report`` once,
in ``_PARAMETERS_DOC``, and substitutes them for the ``{params}`` line at import time. Griffe
reads the source without importing it, so the same substitution is done here.
"""

from __future__ import annotations

import ast
import re

import griffe


class SharedParameters(griffe.Extension):
    """Replace a ``    {params}`` line by the module's ``_PARAMETERS_DOC`` string."""

    def on_function(self, *, func, **kwargs) -> None:
        doc = func.docstring
        if doc is None or "{params}" not in doc.value:
            return
        block = func.module.members.get("_PARAMETERS_DOC")
        if block is None or block.value is None:
            return
        text = ast.literal_eval(str(block.value))
        # griffe stores docstrings dedented: the block loses its 4-space indent too
        lines = [ln[4:] if ln.startswith("    ") else ln for ln in text.strip("\n").splitlines()]
        doc.value = doc.value.replace("{params}", "\n".join(lines))


# Sphinx roles (:func:`x`, :class:`~a.B`) are plain code in Markdown: mkdocstrings does not read them
_ROLE = re.compile(r":(?:func|class|meth|attr|data|mod|exc|obj):`~?([^`]+)`")


class SphinxRoles(griffe.Extension):
    """Turn Sphinx cross-reference roles in docstrings into inline code."""

    def on_instance(self, *, obj, **kwargs) -> None:
        doc = getattr(obj, "docstring", None)
        if doc is not None and ":" in doc.value:
            doc.value = _ROLE.sub(lambda m: f"`{m.group(1)}`", doc.value)
