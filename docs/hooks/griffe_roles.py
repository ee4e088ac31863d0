"""Griffe extension: the Sphinx roles of the docstrings (``:func:`x```) as Markdown for the API
reference, links where the reference renders ``x``, code otherwise (the same conversion as the
env pages, :func:`env_pages.roles_to_markdown`)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import griffe

_spec = importlib.util.spec_from_file_location("env_pages", Path(__file__).with_name(
    "env_pages.py"))
env_pages = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(env_pages)


class SphinxRoles(griffe.Extension):
    """Rewrite each docstring's roles once the object tree is built."""

    def on_object(self, *, obj, loader, **kwargs) -> None:  # noqa: ARG002
        doc = obj.docstring
        if doc is not None and ":" in doc.value and not obj.is_alias:
            doc.value = env_pages.roles_to_markdown(doc.value, obj.module.path)
