"""The docs site: it builds in strict mode, and every env id has its page from the code.

``mkdocs build --strict`` fails on a broken link or anchor, a page missing from the nav, a
docstring mkdocstrings cannot parse or a cross-reference it cannot resolve. The build needs the
``docs`` extra; without mkdocs that test skips, the others run.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import airship_gym  # noqa: F401  (registers the ids)
from airship_gym.envs.station_keeping import StationKeepingEnv

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("env_pages", ROOT / "docs" / "hooks" /
                                               "env_pages.py")
env_pages = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(env_pages)

IDS = sorted(i for i in gym.registry if i.startswith("airship_gym/"))


def _nav_files(nav) -> list[str]:
    out = []
    for item in nav:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        out.extend(_nav_files(value) if isinstance(value, list) else [value])
    return out


class _Loader(yaml.SafeLoader):
    """mkdocs.yml may hold tags of MkDocs' own (``!ENV``, ``!!python/name``); none is used
    now, so the safe loader reads it."""


def test_the_env_docstring_has_gymnasium_s_sections_in_order():
    sections = env_pages.template_sections(StationKeepingEnv.__doc__)
    assert [s for s in sections if s in env_pages.TEMPLATE] == list(env_pages.TEMPLATE)


def test_every_registered_id_has_its_page_in_the_nav():
    nav = _nav_files(yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=_Loader)["nav"])
    for env_id in IDS:
        name = env_id.split("/", 1)[1]
        page = ROOT / "docs" / "envs" / f"{name}.md"
        assert f"envs/{name}.md" in nav
        assert f"<!-- env-page: {env_id} -->" in page.read_text()
    for f in nav:
        assert (ROOT / "docs" / f).is_file(), f


def test_the_page_is_the_registration_and_the_docstring():
    """The v1 page states v1's registered arguments and 24 observations, and carries the
    docstring's Version History word for word (roles aside)."""
    page = env_pages.env_page("airship_gym/StationKeeping-v1")
    assert "`integrator=True`" in page and "`sensor_noise=True`" in page
    assert "`Box(-high, high, (24,), float32)`" in page
    assert "`max_episode_steps=1200`" in page
    history = StationKeepingEnv.__doc__.split("## Version History")[1]
    assert " ".join(history.split()) in " ".join(page.split())
    assert "`Box(-high, high, (21,), float32)`" in env_pages.env_page(
        "airship_gym/StationKeeping-v0")


def test_roles_become_api_links_or_code():
    ctx = "airship_gym.envs.station_keeping"
    md = env_pages.roles_to_markdown(
        ":func:`airship_gym.envs.actions.action_to_physical` "
        ":class:`~airship_gym.parameters.ParameterDistribution` :mod:`.kernels` "
        ":data:`AIRSHIP_OBS` :mod:`agents.controllers.ppo.asymmetric`", ctx)
    assert md == ("[`airship_gym.envs.actions.action_to_physical`]"
                  "[airship_gym.envs.actions.action_to_physical] "
                  "[`ParameterDistribution`][airship_gym.parameters.uncertainty."
                  "ParameterDistribution] `kernels` `AIRSHIP_OBS` "
                  "`agents.controllers.ppo.asymmetric`")


def test_links_to_files_outside_docs_become_code():
    f = env_pages.outside_links_to_code
    link = "[`agents/controllers/ppo/asymmetric.py`](../agents/controllers/ppo/asymmetric.py)"
    assert f(link, "agents.md") == "`agents/controllers/ppo/asymmetric.py`"
    assert f("[the config](../../agents/a.yml#L3)", "studies/x.md") == \
        "the config (`agents/a.yml`)"
    assert f("[model](../model.md#a)", "studies/x.md") == "[model](../model.md#a)"
    assert f("[model](model.md)", "agents.md") == "[model](model.md)"


@pytest.mark.skipif(any(importlib.util.find_spec(m) is None
                        for m in ("mkdocs", "material", "mkdocstrings_handlers.python")),
                    reason="needs the docs extra (mkdocs-material, mkdocstrings[python])")
def test_the_site_builds_in_strict_mode(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NO_MKDOCS_2_WARNING": "1",
           "PYTHONWARNINGS": "ignore::DeprecationWarning"}
    # not --quiet: it drops the warnings before strict mode counts them
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "--config-file", str(ROOT / "mkdocs.yml"),
                           "--site-dir", str(tmp_path / "site")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "WARNING" not in proc.stderr, proc.stderr[-3000:]
    site = tmp_path / "site"
    for env_id in IDS:
        html = (site / "envs" / env_id.split("/", 1)[1] / "index.html").read_text()
        for section in env_pages.TEMPLATE:
            assert f">{section}<" in html, (env_id, section)
    api = (site / "api" / "envs" / "index.html").read_text()
    assert 'id="airship_gym.envs.station_keeping.StationKeepingEnv"' in api
    assert 'id="agents.controllers.registry.load_policy"' in (site / "api" / "agents" /
                                                  "index.html").read_text()
    assert "Earlier in-place changes" in (site / "changelog" / "index.html").read_text()


def _python_blocks(path):
    import re

    return re.findall(r"```python\n(.*?)```", path.read_text(), re.S)


@pytest.mark.parametrize("page", ["README.md", "docs/index.md"])
def test_the_python_snippets_of_the_front_pages_run(page, monkeypatch):
    """Every ``python`` block of the README and the docs' home page runs as written (the env
    loop shortened, a suite replaced by the 10-episode smoke suite): a moved import fails
    here."""
    from agents.evaluation import episodes

    blocks = _python_blocks(ROOT / page)
    assert blocks, page
    real = episodes.evaluate_policy_on_suite
    monkeypatch.setattr(episodes, "evaluate_policy_on_suite",
                        lambda policy, suite="small", **kw: real(
                            policy, "smoke", **{**kw, "progress": False}))
    for code in blocks:
        code = code.replace("range(1200)", "range(20)").replace("num_envs=1024", "num_envs=4")
        exec(compile(code, page, "exec"), {"__name__": "snippet"})


#: Modules of ``airship_gym`` left out of the API reference: compiled internals behind public
#: faces (``AirshipModel`` for the dynamics kernels and the parameter packing, ``EnvPlant`` and
#: the envs for the env kernels).
INTERNAL_MODULES = {"airship_gym.dynamics.core", "airship_gym.dynamics.layout",
                    "airship_gym.envs.kernels"}


def test_every_public_module_of_airship_gym_is_in_the_api_reference():
    rendered = set()
    for page in (ROOT / "docs" / "api").glob("*.md"):
        rendered |= set(re.findall(r"^::: ([\w.]+)", page.read_text(), flags=re.M))
    modules = set()
    for path in (ROOT / "airship_gym").rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not any(x.startswith("_") for x in parts):
            modules.add(".".join(parts))
    assert sorted(modules - INTERNAL_MODULES - rendered) == []
    assert INTERNAL_MODULES <= modules  # no stale entry
