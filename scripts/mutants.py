"""Mutation points drawn at random from the package's source, for a mutation check of the suite.

A mutation is one token changed: a comparison (``<`` and ``<=``, ``>`` and ``>=``, ``==`` and
``!=`` swapped), an arithmetic operator (``+`` and ``-``, ``*`` and ``/``) or a number (an
integer, often an index, plus one; a real doubled). The candidates are every such token in the
files of ``AREAS`` outside docstrings, error messages and ``raise`` statements; ``list``
shuffles them with a seed and prints the first ``n``, so a set is drawn, not chosen::

    python scripts/mutants.py list --seed 2026 -n 40
    python scripts/mutants.py apply TREE '["airship_gym/envs/kernels.py", 172, 45, 48, "bin"]'

``apply`` changes that one token in a copy of the tree (``TREE``); run the tests there, with the
compiled caches (``*.nbi``, ``*.nbc``) removed first. docs/studies/mutation-testing.md has the
sets drawn so far and what caught each mutation.
"""

from __future__ import annotations

import argparse
import ast
import json
import random
import sys
from pathlib import Path

AREAS = (
    "airship_gym/envs/rewards.py", "agents/evaluation/episodes.py", "airship_gym/envs/sampling.py",
    "airship_gym/simulation/wind.py", "airship_gym/envs/avionics.py",
    "airship_gym/envs/kernels.py", "airship_gym/dynamics/core.py", "agents/closed_loop/check.py",
    "agents/controllers/lqr/policies.py", "agents/training/train.py",
    "airship_gym/envs/observation.py",
    "airship_gym/dynamics/draws.py", "airship_gym/parameters/uncertainty.py",
    "agents/training/warm_start.py", "airship_gym/envs/rng.py", "airship_gym/util/validation.py",
    "airship_gym/util/io.py", "airship_gym/envs/actions.py",
    "airship_gym/envs/station_keeping.py", "airship_gym/envs/vector.py",
    "airship_gym/parameters/airship.py", "airship_gym/analysis/trim.py",
    "airship_gym/analysis/linearize.py", "agents/experiments/aggregate.py",
    "agents/controllers/ppo/policy.py",
)
_CMP = {ast.Lt: ("<", "<="), ast.LtE: ("<=", "<"), ast.Gt: (">", ">="), ast.GtE: (">=", ">"),
        ast.Eq: ("==", "!="), ast.NotEq: ("!=", "==")}
_BIN = {ast.Add: ("+", "-"), ast.Sub: ("-", "+"), ast.Mult: ("*", "/"), ast.Div: ("/", "*")}
_MESSAGE_CALLS = ("print", "ValueError", "TypeError", "_bad", "warn")


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def _in_message(node: ast.AST, parents: dict) -> bool:
    p = parents.get(id(node))
    while p is not None:
        if isinstance(p, (ast.Raise, ast.JoinedStr, ast.Assert)):
            return True
        if isinstance(p, ast.Call) and isinstance(p.func, ast.Name) \
                and p.func.id in _MESSAGE_CALLS:
            return True
        p = parents.get(id(p))
    return False


def candidates(root: Path) -> list[tuple]:
    """Every mutation point of ``AREAS`` under ``root``, in file and tree order.

    Each is ``(file, line, col0, col1, kind, (old, new))``: the token lies in
    ``line[col0:col1]``; ``kind`` is ``"cmp"``, ``"bin"`` or ``"const"``.
    """
    out = []
    for rel in AREAS:
        src = (root / rel).read_text()
        tree = ast.parse(src)
        lines = src.splitlines()
        parents = {id(ch): node for node in ast.walk(tree) for ch in ast.iter_child_nodes(node)}
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if _in_message(node, parents):
                continue
            if isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in _CMP:
                a, b = node.left, node.comparators[0]
                if a.end_lineno == b.lineno:
                    out.append((rel, a.end_lineno, a.end_col_offset, b.col_offset, "cmp",
                                _CMP[type(node.ops[0])]))
            elif isinstance(node, ast.BinOp) and type(node.op) in _BIN:
                a, b = node.left, node.right
                if a.end_lineno != b.lineno:
                    continue
                if _BIN[type(node.op)][0] not in lines[a.end_lineno - 1][a.end_col_offset:
                                                                         b.col_offset]:
                    continue
                if isinstance(a, ast.Constant) and isinstance(a.value, str):
                    continue
                out.append((rel, a.end_lineno, a.end_col_offset, b.col_offset, "bin",
                            _BIN[type(node.op)]))
            elif (isinstance(node, ast.Constant) and type(node.value) in (int, float)
                  and id(node) not in docs):
                p = parents.get(id(node))
                if isinstance(p, ast.keyword) and p.arg in ("stacklevel", "indent"):
                    continue
                out.append((rel, node.lineno, node.col_offset, node.end_col_offset, "const",
                            (repr(node.value), None)))
    return out


def mutate_line(line: str, cand: tuple) -> str | None:
    """``line`` with the candidate's token changed, or None where it cannot be."""
    _, _, c0, c1, kind, (old, new) = cand
    if kind in ("cmp", "bin"):
        seg = line[c0:c1]
        i = seg.index(old)
        if kind == "cmp" and old in ("<", ">") and seg[i:i + 2] in ("<=", ">="):
            return None
        return line[:c0] + seg[:i] + new + seg[i + len(old):] + line[c1:]
    try:
        v = ast.literal_eval(line[c0:c1])
    except (ValueError, SyntaxError):
        return None
    nv = v + 1 if isinstance(v, int) else (v * 2 if v != 0 else 1.0)
    return line[:c0] + repr(nv) + line[c1:]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    ls = sub.add_parser("list", help="print n mutation points drawn with a seed (JSON lines)")
    ls.add_argument("--seed", type=int, required=True)
    ls.add_argument("-n", type=int, default=40)
    ls.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1])
    apply = sub.add_parser("apply", help="apply one mutation point in a copy of the tree")
    apply.add_argument("tree", type=Path)
    apply.add_argument("point", help='JSON: ["file", line, col0, col1, kind]')
    args = ap.parse_args(argv)
    if args.cmd == "list":
        if args.n < 1:
            ap.error(f"-n must be >= 1, got {args.n}")
        cands = candidates(args.root)
        random.Random(args.seed).shuffle(cands)
        for c in cands[:args.n]:
            line = (args.root / c[0]).read_text().splitlines()[c[1] - 1]
            new = mutate_line(line, c)
            print(json.dumps({"point": list(c[:5]), "old": line.strip(),
                              "new": None if new is None else new.strip()}))
        print(f"{len(cands)} candidates", file=sys.stderr)
        return 0
    try:
        point = json.loads(args.point)
    except json.JSONDecodeError as exc:
        ap.error(f"point must be JSON, got {args.point!r} ({exc})")
    for c in candidates(args.tree):
        if list(c[:5]) == point:
            break
    else:
        ap.error(f"no mutation point {args.point} in {args.tree}")
    path = args.tree / c[0]
    lines = path.read_text().split("\n")
    new = mutate_line(lines[c[1] - 1], c)
    if new is None or new == lines[c[1] - 1]:
        ap.error(f"point {args.point} cannot be mutated")
    lines[c[1] - 1] = new
    path.write_text("\n".join(lines))
    print(new.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
