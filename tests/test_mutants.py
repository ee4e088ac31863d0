"""tests/mutation/mutants.py: the mutation points of docs/studies/mutation-testing.md are drawn
reproducibly from the product's source files, found by walking the package tree, and applied
one token at a time."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.mutation import mutants

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tests" / "mutation" / "mutants.py"


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_the_same_seed_draws_the_same_points_and_another_seed_others():
    a, b, c = (_run("list", "--seed", s, "-n", "12") for s in ("7", "7", "8"))
    assert a.returncode == b.returncode == c.returncode == 0
    assert a.stdout == b.stdout and a.stdout != c.stdout
    points = [json.loads(line)["point"] for line in a.stdout.splitlines()]
    assert len(points) == 12 and len({tuple(p) for p in points}) == 12


def test_the_targets_are_every_source_file_of_both_packages_and_nothing_else(tmp_path):
    """The harness finds its files by walking the tree: a module added (or moved) anywhere in
    a package is a target; tests, scripts, caches and data are not."""
    found = mutants.targets(ROOT)
    on_disk = sorted(p.relative_to(ROOT).as_posix() for pkg in ("airship_gym", "agents")
                     for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts)
    assert found == on_disk
    assert "airship_gym/envs/kernels.py" in found and "agents/controllers/ppo/policy.py" in found
    assert not any(f.startswith(("tests/", "scripts/", "docs/")) for f in found)
    # a tree of its own: a module in a new subpackage is found, a cache and a data file not
    for rel in ("agents/controllers/new/thing.py", "airship_gym/a.py",
                "agents/__pycache__/x.py", "agents/pretrained/notes.txt", "scripts/s.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x = 1 + 2\n")
    assert mutants.targets(tmp_path) == ["agents/controllers/new/thing.py", "airship_gym/a.py"]
    assert mutants.targets(tmp_path, "agents/controllers") == ["agents/controllers/new/thing.py"]
    assert {c[0] for c in mutants.candidates(tmp_path)} == set(mutants.targets(tmp_path))


def test_apply_changes_one_token_of_one_line(tmp_path):
    for rel in mutants.targets(ROOT):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, tmp_path / rel)
    cands = mutants.candidates(tmp_path)
    kinds = {c[4] for c in cands}
    assert kinds == {"cmp", "bin", "const"}
    # the first comparison, operator and number that can be mutated
    for kind in ("cmp", "bin", "const"):
        c = next(c for c in cands if c[4] == kind and mutants.mutate_line(
            (tmp_path / c[0]).read_text().splitlines()[c[1] - 1], c) is not None)
        before = (tmp_path / c[0]).read_text().split("\n")
        r = _run("apply", str(tmp_path), json.dumps(list(c[:5])))
        assert r.returncode == 0, r.stderr
        after = (tmp_path / c[0]).read_text().split("\n")
        changed = [i for i, (x, y) in enumerate(zip(before, after, strict=True)) if x != y]
        assert changed == [c[1] - 1]
        old, new = before[c[1] - 1], after[c[1] - 1]
        assert new != old
        if kind == "bin":  # one operator character for another
            assert len(new) == len(old)
            assert sum(x != y for x, y in zip(old, new, strict=True)) == 1
        (tmp_path / c[0]).write_text("\n".join(before))


@pytest.mark.parametrize("args, match", [
    (("apply", str(ROOT), "not json"), "point must be JSON"),
    (("apply", str(ROOT), '["airship_gym/envs/kernels.py", 1, 0, 1, "bin"]'),
     "no mutation point"),
    (("apply", str(ROOT), '["scripts/evaluate.py", 1, 0, 1, "bin"]'), "no mutation point"),
    (("list", "--seed", "1", "--under", "no/such/folder"), "no source files"),
    (("list", "--seed", "1", "-n", "0"), "-n must be >= 1"),
])
def test_bad_arguments_are_refused_naming_them(args, match):
    r = _run(*args)
    assert r.returncode == 2 and match in r.stderr
