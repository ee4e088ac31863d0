"""The package layout: no import circle (the imports inside functions counted), every module
importable on its own, each layer importing only the layers before it, and no module left at an
old path.

``airship_gym``, in the order the data flows: ``parameters`` (and its uncertainty) ->
``dynamics`` -> ``simulation`` (simulator and wind) -> ``analysis`` -> ``envs`` (with the
vector env and its SB3 adapter); ``util`` is shared by all of them; it never imports
``agents``.

``agents``, by what it does: ``controllers`` (the interface, the registry, PPO, LQR, MPC) <-
``evaluation`` <- ``training`` <- ``experiments``; ``closed_loop`` depends on the controllers
through their interface (``agents.controllers.base``) alone; ``io`` is shared by all of them.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("airship_gym", "agents")
#: Where the layers of ``airship_gym`` may import from (besides the standard library and third
#: parties): each layer only from the layers before it, and from ``util``.
LAYERS = ["util", "parameters", "dynamics", "simulation", "analysis", "envs"]
#: Where the sub-packages of ``agents`` may import from, within ``agents`` (each may import
#: ``airship_gym``).
AGENT_LAYERS = {
    "io": set(),
    "controllers": {"io"},
    "evaluation": {"io", "controllers"},
    "training": {"io", "controllers", "evaluation"},
    "closed_loop": {"io", "controllers"},
    "experiments": {"io", "controllers", "evaluation", "training", "closed_loop"},
}
#: The modules the closed-loop check may reach of ``agents.controllers``: the interface.
INTERFACE = {"agents.controllers", "agents.controllers.base"}
#: Module paths that moved; nothing may stand there any more (no re-exporting shim).
OLD_PATHS = ("airship_gym.params", "airship_gym.uncertainty", "airship_gym.simulator",
             "airship_gym.wind", "airship_gym.vector", "airship_gym.benchmarks",
             "agents.aggregate", "agents.asymmetric", "agents.curriculum", "agents.env_loop",
             "agents.eval_lib", "agents.lqr", "agents.policies", "agents.rollout_lib",
             "agents.smooth_ppo", "agents.suites", "agents.sweep", "agents.symmetric",
             "agents.train_lib", "agents.warm_start", "agents.zoo")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path, lazy: bool) -> set[str]:
    """The package modules that importing ``name`` runs: module level only, or (``lazy``)
    also the imports inside functions. Importing ``a.b.c`` runs the packages ``a.b`` too
    (not the ancestors of ``name`` itself, already running)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    nodes = ast.walk(tree) if lazy else _module_level(tree.body)
    targets = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            targets |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                src = ".".join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ""
            targets.add(src)
            targets |= {f"{src}.{a.name}" for a in node.names}
    out = set()
    for t in targets:
        parts = t.split(".")
        for k in range(1, len(parts) + 1):
            m = ".".join(parts[:k])
            if m in MODULES and m != name and not name.startswith(m + "."):
                out.add(m)
    return out


def _module_level(body):
    """The statements that run at import: the module's own, into if/try/with blocks, not into
    functions or classes' methods."""
    for node in body:
        yield node
        if isinstance(node, (ast.If, ast.Try, ast.With)):
            for field in ("body", "orelse", "finalbody", "handlers"):
                for child in getattr(node, field, []):
                    yield from _module_level(child.body if isinstance(
                        child, ast.ExceptHandler) else [child])


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _graph(lazy: bool) -> dict[str, set[str]]:
    return {m: _imports(m, p, lazy) for m, p in MODULES.items()}


@pytest.mark.parametrize("lazy", [False, True], ids=["at-import", "with-lazy-imports"])
def test_no_import_circle(lazy):
    """Not at import time (a circular ImportError waiting for the right entry point, whatever
    module a program imports first), and not through the imports inside functions either (the
    vector env and its SB3 adapter, the closed loop and its env loop, the policies and the LQR
    imported each other that way)."""
    assert _cycles(_graph(lazy)) == []
    assert "airship_gym.envs.sb3" not in _graph(True)["airship_gym.envs.vector"]


def test_layers_import_only_the_layers_before_them():
    """``parameters`` imports only ``util``; ``dynamics`` also ``parameters``; and so on up to
    ``envs``; no module of ``airship_gym`` imports ``agents``."""
    for m, p in MODULES.items():
        parts = m.split(".")
        if parts[0] != "airship_gym":
            continue
        for t in _imports(m, p, lazy=True):
            tp = t.split(".")
            assert tp[0] == "airship_gym", f"{m} imports {t}"
            if len(parts) < 2 or parts[1] not in LAYERS:
                continue
            rank = LAYERS.index(parts[1])
            assert len(tp) > 1 and tp[1] in LAYERS[:rank + 1], f"{m} imports {t}, a later layer"


def test_agents_layers_import_only_the_layers_before_them():
    """``controllers`` <- ``evaluation`` <- ``training`` <- ``experiments``, ``closed_loop``
    on the controllers' interface alone, the imports inside functions included."""
    subs = {p.name for p in (ROOT / "agents").iterdir() if (p / "__init__.py").exists()}
    subs |= {p.stem for p in (ROOT / "agents").glob("*.py") if p.stem != "__init__"}
    assert subs == set(AGENT_LAYERS)
    for m, p in MODULES.items():
        parts = m.split(".")
        if parts[0] != "agents" or len(parts) < 2:
            continue
        allowed = AGENT_LAYERS[parts[1]] | {parts[1]}
        for t in _imports(m, p, lazy=True):
            tp = t.split(".")
            if tp[0] != "agents" or len(tp) < 2:
                continue
            assert tp[1] in allowed, f"{m} imports {t}, a layer after its own"
            if parts[1] == "closed_loop" and tp[1] == "controllers":
                assert t in INTERFACE, f"{m} imports {t}, not the controllers' interface"


def test_no_module_at_an_old_path():
    """The old module paths are gone (no re-exporting shims); the top levels hold the
    sub-packages (and ``agents.io``) alone."""
    loose = sorted(p.stem for p in (ROOT / "airship_gym").glob("*.py") if p.stem != "__init__")
    assert loose == []
    loose = sorted(p.stem for p in (ROOT / "agents").glob("*.py") if p.stem != "__init__")
    assert loose == ["io"]
    for old in OLD_PATHS:
        assert old not in MODULES and importlib.util.find_spec(old) is None, old
    for m, p in MODULES.items():
        doc = ast.get_docstring(ast.parse(p.read_text())) or ""
        assert not doc.startswith("Moved to"), m
    for pkg in PACKAGES:  # every folder of modules is a package (no namespace package)
        for d in {p.parent for p in (ROOT / pkg).rglob("*.py")}:
            assert (d / "__init__.py").is_file(), d


def _run_fresh(code: str) -> tuple[str, int, str]:
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    return code, r.returncode, (r.stderr.strip().splitlines() or [""])[-1]


#: Entry points imported first in a fresh interpreter: the packages and the modules that were
#: import circles (each module as the first import is the static check's job: one interpreter
#: per module is 80 of them).
ENTRY_POINTS = ("airship_gym", "airship_gym.envs.vector", "airship_gym.envs.sb3", "agents",
                "agents.closed_loop.loop", "agents.controllers.lqr.policies",
                "agents.controllers.registry", "agents.controllers.mpc")


def test_modules_import_in_a_fresh_interpreter():
    """Each entry point as the first import of a new interpreter, and one interpreter that
    imports every module of both packages (modules needing an optional dependency that is not
    installed are left out)."""
    optional = {"airship_gym.envs.sb3": "stable_baselines3", "agents.training.zoo": "rl_zoo3",
                "agents.experiments.benchmarks": "stable_baselines3"}
    missing = {m for m, dep in optional.items() if importlib.util.find_spec(dep) is None}
    every = [m for m in MODULES if not any(m == x or m.startswith(x + ".") for x in missing)]
    codes = [f"import {m}" for m in ENTRY_POINTS if m not in missing]
    codes.append("import importlib\nfor m in " + repr(every) + ": importlib.import_module(m)")
    with ThreadPoolExecutor(max_workers=2) as pool:
        failed = [(c[:60], err) for c, rc, err in pool.map(_run_fresh, codes) if rc]
    assert failed == []


def _kernel_row_names(module: str) -> list[str]:
    """Names of the env kernels' row layout (``E_*`` and ``C_*`` offsets of
    ``airship_gym.envs.kernels``) that ``module`` reads."""
    path = MODULES[module]
    tree = ast.parse(path.read_text())
    parts = (module if path.name == "__init__.py" else module.rpartition(".")[0]).split(".")
    aliases, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            aliases |= {a.asname for a in node.names
                        if a.name == "airship_gym.envs.kernels" and a.asname}
        elif isinstance(node, ast.ImportFrom):
            base = parts[:len(parts) - node.level + 1] if node.level else []
            name = ".".join(base + ([node.module] if node.module else []))
            if name == "airship_gym.envs.kernels":
                found += [a.name for a in node.names if a.name[:2] in ("E_", "C_")]
            elif name == "airship_gym.envs":
                aliases |= {a.asname or a.name for a in node.names if a.name == "kernels"}
    found += [node.attr for node in ast.walk(tree)
              if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
              and node.value.id in aliases and node.attr[:2] in ("E_", "C_")]
    return found


def test_agents_use_the_env_model_not_its_row_layout():
    """Controllers and analyses reach the env's deterministic model through
    ``airship_gym.envs.plant``; the compiled kernels' row offsets stay inside the env."""
    users = {m: names for m in MODULES if m.startswith("agents")
             if (names := _kernel_row_names(m))}
    assert users == {}
    # the check sees a use: the plant module itself reads the layout
    assert "E_X" in _kernel_row_names("airship_gym.envs.plant")


def test_tests_mirror_the_packages():
    """``tests/<package>/<subpackage>/`` for every sub-package with code, and no test folder
    without its package."""
    for pkg in PACKAGES:
        subs = {d.name for d in (ROOT / pkg).iterdir()
                if (d / "__init__.py").is_file() and any(d.glob("*.py"))}
        tdirs = {d.name for d in (ROOT / "tests" / pkg).iterdir()
                 if d.is_dir() and d.name != "__pycache__"}
        assert tdirs == subs, (pkg, tdirs ^ subs)
        for d in tdirs:
            assert (ROOT / "tests" / pkg / d / "__init__.py").is_file()
            assert list((ROOT / "tests" / pkg / d).glob("test_*.py")), (pkg, d)
