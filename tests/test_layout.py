"""The package layout: no import circle, every module importable on its own, the old module
paths still importable.

The layers, in the order the data flows: ``parameters`` (and its uncertainty) -> ``dynamics``
-> ``simulation`` (simulator and wind) -> ``analysis`` -> ``envs`` (with the vector env and its
SB3 adapter) -> ``agents``; ``util`` is shared by all of them and ``benchmarks`` measures them.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("airship_gym", "agents")
#: Where the layers may import from (besides the standard library and third parties): each
#: layer only from the layers before it, and from ``util``.
LAYERS = ["util", "parameters", "dynamics", "simulation", "analysis", "envs"]
#: The old module paths, now thin re-exports of their new homes.
MOVED = {"airship_gym.params": "airship_gym.parameters.airship",
         "airship_gym.uncertainty": "airship_gym.parameters.uncertainty",
         "airship_gym.simulator": "airship_gym.simulation.simulator",
         "airship_gym.wind": "airship_gym.simulation.wind",
         "airship_gym.vector": "airship_gym.envs.vector"}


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


@pytest.mark.parametrize("lazy", [False, True], ids=["at-import", "with-lazy-imports"])
def test_no_import_circle(lazy):
    """Not at import time (a circular ImportError waiting for the right entry point, whatever
    module a program imports first), and in ``airship_gym`` not through the imports inside
    functions either (the vector env and its SB3 adapter imported each other that way)."""
    mods = {m: p for m, p in MODULES.items() if not lazy or m.startswith("airship_gym")}
    graph = {m: _imports(m, p, lazy) & set(mods) for m, p in mods.items()}
    assert _cycles(graph) == []
    assert "airship_gym.envs.sb3" not in graph["airship_gym.envs.vector"]


def test_layers_import_only_the_layers_before_them():
    """``parameters`` imports only ``util``; ``dynamics`` also ``parameters``; and so on up to
    ``envs``; none of them imports ``agents`` or ``benchmarks``."""
    for m, p in MODULES.items():
        parts = m.split(".")
        if parts[0] != "airship_gym" or len(parts) < 2 or parts[1] not in LAYERS:
            continue
        rank = LAYERS.index(parts[1])
        for t in _imports(m, p, lazy=True):
            tp = t.split(".")
            assert tp[0] == "airship_gym" and len(tp) > 1, (m, t)
            assert tp[1] in LAYERS[:rank + 1], f"{m} imports {t}, a later layer"


def test_the_top_level_holds_the_subpackages_and_the_moved_paths_only():
    loose = sorted(p.stem for p in (ROOT / "airship_gym").glob("*.py") if p.stem != "__init__")
    assert loose == sorted(m.rpartition(".")[2] for m in MOVED)
    for old in MOVED:
        assert "Moved to" in MODULES[old].read_text().split('"""')[1]


def _run_fresh(code: str) -> tuple[str, int, str]:
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    return code, r.returncode, (r.stderr.strip().splitlines() or [""])[-1]


#: Entry points imported first in a fresh interpreter: the package, the two modules that were
#: an import circle, and the re-exports of the old paths (each module as the first import is
#: the static check's job: one interpreter per module is 60 of them).
ENTRY_POINTS = ("airship_gym", "airship_gym.envs.vector", "airship_gym.envs.sb3",
                "airship_gym.vector")


def test_modules_import_in_a_fresh_interpreter():
    """Each entry point as the first import of a new interpreter, and one interpreter that
    imports every module of both packages (modules needing an optional dependency that is not
    installed are left out)."""
    import importlib.util

    optional = {"airship_gym.envs.sb3": "stable_baselines3", "agents.zoo": "rl_zoo3",
                "airship_gym.benchmarks": "stable_baselines3"}
    missing = {m for m, dep in optional.items() if importlib.util.find_spec(dep) is None}
    every = [m for m in MODULES if not any(m == x or m.startswith(x + ".") for x in missing)]
    codes = [f"import {m}" for m in ENTRY_POINTS if m not in missing]
    codes.append("import importlib\nfor m in " + repr(every) + ": importlib.import_module(m)")
    with ThreadPoolExecutor(max_workers=2) as pool:
        failed = [(c[:60], err) for c, rc, err in pool.map(_run_fresh, codes) if rc]
    assert failed == []


def test_the_old_module_paths_give_the_same_objects():
    import importlib

    for old, new in MOVED.items():
        o, n = importlib.import_module(old), importlib.import_module(new)
        assert o.__all__ and all(getattr(o, k) is getattr(n, k) for k in n.__all__)
    from airship_gym.envs import sb3
    from airship_gym.vector import StationKeepingSB3VecEnv, make_sb3_vec_env

    assert StationKeepingSB3VecEnv is sb3.StationKeepingSB3VecEnv
    assert make_sb3_vec_env is sb3.make_sb3_vec_env
    from airship_gym.parameters.airship import _DEGREE_FIELDS as moved
    from airship_gym.params import _DEGREE_FIELDS  # private names too

    assert _DEGREE_FIELDS is moved
