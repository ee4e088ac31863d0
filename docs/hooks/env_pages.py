"""MkDocs hook: the env pages are written from the code, so that page and code cannot drift.

A page holding the marker ``<!-- env-page: airship_gym/StationKeeping-v1 -->`` gets, in its
place, a table of the id's registration (entry points, registered keyword arguments, episode
length, the spaces of ``gym.make(id)``) and the docstring of the env class, whose sections are
Gymnasium's template (Description, Action Space, Observation Space, Rewards, Starting State,
Episode End, Arguments, Version History). The docstring's Sphinx roles (``:func:`x```) become
links into the API reference where ``x`` is rendered there, code otherwise.
"""

from __future__ import annotations

import importlib
import inspect
import posixpath
import re
import sys
import warnings
from pathlib import Path

#: The modules whose public, documented classes and functions the API reference renders.
API_MODULES = (
    "airship_gym.parameters.airship", "airship_gym.parameters.uncertainty",
    "airship_gym.dynamics.model", "airship_gym.dynamics.draws",
    "airship_gym.simulation.simulator", "airship_gym.simulation.wind",
    "airship_gym.analysis.trim", "airship_gym.analysis.linearize", "airship_gym.analysis.modes",
    "airship_gym.analysis.loci", "airship_gym.analysis.hover_analytic",
    "airship_gym.analysis.report", "airship_gym.analysis.study", "airship_gym.analysis.plotting",
    "airship_gym.analysis.demo",
    "airship_gym.envs.station_keeping", "airship_gym.envs.vector", "airship_gym.envs.sb3",
    "airship_gym.envs.actions", "airship_gym.envs.observation", "airship_gym.envs.rewards",
    "airship_gym.envs.sampling", "airship_gym.envs.avionics", "airship_gym.envs.rng",
    "airship_gym.envs.rendering",
    "airship_gym.util.validation", "airship_gym.util.io", "airship_gym.util.plotting",
)
#: The sections every env docstring must have, in this order (Gymnasium's template).
TEMPLATE = ("Description", "Action Space", "Observation Space", "Rewards", "Starting State",
            "Episode End", "Arguments", "Version History")

#: A Markdown link to a file of the repository outside ``docs/`` (``[x](../agents/a.py)``).
OUTSIDE_LINK = re.compile(r"\[([^\]]+)\]\(((?:\.\./)+)([^)#\s]+)(#[^)\s]*)?\)")
MARKER = re.compile(r"<!--\s*env-page:\s*(\S+)\s*-->")
ROLE = re.compile(r":(func|class|mod|meth|attr|data|obj):`(~?)([^`]+)`")


def _resolve(target: str, context: str):
    """The object a role names (``.x`` relative to the package of ``context``), or None."""
    if target.startswith("."):
        target = context.rsplit(".", 1)[0] + target
    elif "." not in target:
        target = f"{context}.{target}"
    if not target.startswith("airship_gym."):
        return None  # outside the package whose members the reference links (agents, numpy)
    parts = target.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for p in parts[cut:]:
                obj = getattr(obj, p)
        except AttributeError:
            return None
        return obj
    return None


def _identifier(obj) -> str | None:
    """The API reference's anchor for ``obj``, or None when the reference does not render it."""
    if inspect.ismodule(obj):
        return obj.__name__ if obj.__name__ in API_MODULES else None
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if module not in API_MODULES or not qualname or not getattr(obj, "__doc__", None):
        return None
    if any(p.startswith("_") for p in qualname.split(".")) or "<locals>" in qualname:
        return None
    return f"{module}.{qualname}"


def roles_to_markdown(text: str, context: str) -> str:
    """Replace the Sphinx roles of ``text`` (a docstring of module ``context``)."""
    def sub(m: re.Match) -> str:
        short, target = m.group(2), m.group(3)
        shown = target.rsplit(".", 1)[-1] if short else target.lstrip(".")
        obj = _resolve(target, context)
        ident = _identifier(obj) if obj is not None else None
        return f"[`{shown}`][{ident}]" if ident else f"`{shown}`"
    return ROLE.sub(sub, text)


def template_sections(doc: str) -> list[str]:
    """The ``## `` headings of a docstring, in order."""
    return [line[3:].strip() for line in inspect.cleandoc(doc).splitlines()
            if line.startswith("## ")]


def env_page(env_id: str) -> str:
    """The Markdown of the page of ``env_id``: registration table, then the env docstring."""
    import gymnasium as gym

    import airship_gym  # noqa: F401  (registers the ids)

    spec = gym.spec(env_id)
    module_name, cls_name = spec.entry_point.split(":")
    cls = getattr(importlib.import_module(module_name), cls_name)
    with warnings.catch_warnings():  # gym.make warns that v0 is not the newest version
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(env_id)
    try:
        obs_space, act_space = env.observation_space, env.action_space
    finally:
        env.close()
    kwargs = ", ".join(f"`{k}={v!r}`" for k, v in spec.kwargs.items()) or "none (the defaults)"
    doc = inspect.cleandoc(cls.__doc__)
    missing = [s for s in TEMPLATE if s not in template_sections(doc)]
    if missing:
        raise ValueError(f"the docstring of {cls_name} lacks the sections {missing}")
    summary, body = doc.split("\n", 1)
    rows = [
        ("Make", f'`gym.make("{env_id}")`'),
        ("Entry point", f"[`{module_name}.{cls_name}`][{module_name}.{cls_name}]"),
        ("Vector entry point", f"`{spec.vector_entry_point}`"),
        ("Registered arguments", kwargs),
        ("Episode length", f"`max_episode_steps={spec.max_episode_steps}`"),
        ("Action Space", f"`Box({act_space.low.min():g}, {act_space.high.max():g}, "
                         f"{act_space.shape}, {act_space.dtype})`"),
        ("Observation Space", f"`Box(-high, high, {obs_space.shape}, {obs_space.dtype})`"),
    ]
    table = "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)
    note = ("The sections below are the docstring of the env class, shared by every id it "
            "registers; the table above is this id's registration.")
    return "\n\n".join([summary, table, note, roles_to_markdown(body.strip(), module_name)])


def on_config(config):
    """Import the packages of the tree being documented (the repository root), not an
    installed copy."""
    root = str(Path(config.config_file_path).resolve().parent)
    if root not in sys.path:
        sys.path.insert(0, root)
    return config


def outside_links_to_code(markdown: str, page_path: str) -> str:
    """Links from a page to repository files outside ``docs/`` (they work when the Markdown is
    read in the repository, not on the site) become the link text and the file's path as
    code."""
    here = posixpath.dirname(f"docs/{page_path}")

    def sub(m: re.Match) -> str:
        path = posixpath.normpath(posixpath.join(here, m.group(2) + m.group(3)))
        if path.startswith("docs/") or path.startswith(".."):
            return m.group(0)
        text = m.group(1)
        return text if text.strip("`") == path else f"{text} (`{path}`)"
    return OUTSIDE_LINK.sub(sub, markdown)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001
    """Replace every env-page marker by the generated page; links to repository files
    outside ``docs/`` become code."""
    markdown = outside_links_to_code(markdown, page.file.src_uri)
    return MARKER.sub(lambda m: env_page(m.group(1)), markdown)
