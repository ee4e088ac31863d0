"""Mutation points drawn at random from the package's source, for a mutation check of the suite.

A mutation is one token changed: a comparison (``<`` and ``<=``, ``>`` and ``>=``, ``==`` and
``!=`` swapped), an arithmetic operator (``+`` and ``-``, ``*`` and ``/``) or a number (an
integer, often an index, plus one; a real doubled). The candidates are every such token in the
product's source files outside docstrings, error messages and ``raise`` statements: every
``*.py`` file under the packages of :data:`PACKAGES` (found by walking the tree of ``--root``,
so a module that moves or is added is found where it is; tests and scripts are not product);
``--under`` narrows the draw to one folder. ``list`` shuffles the candidates with a seed and
prints the first ``n``, so a set is drawn, not chosen::

    python tests/mutation/mutants.py list --seed 2026 -n 40
    python tests/mutation/mutants.py list --seed 2026 -n 20 --under airship_gym/envs
    POINT='["airship_gym/envs/vector.py", 167, 45, 46, "const"]'   # one that list printed
    python tests/mutation/mutants.py apply TREE "$POINT"

``apply`` changes that one token in a copy of the tree (``TREE``); run the tests there, with the
compiled caches (``*.nbi``, ``*.nbc``) removed first. docs/studies/mutation-testing.md has the
sets drawn so far and what caught each mutation (those before the harness walked the tree drew
from a fixed list of 25 files; their points still apply to the revisions they name).
"""

from __future__ import annotations

import argparse
import ast
import json
import random
import sys
from pathlib import Path

#: The product's packages, folders under the root of the tree.
PACKAGES = ("airship_gym", "agents")
#: The root of this checkout (``tests/mutation/`` is two levels below it).
ROOT = Path(__file__).resolve().parents[2]


def targets(root: Path, under: str | None = None) -> list[str]:
    """The source files mutated: every ``*.py`` file of :data:`PACKAGES` under ``root``
    (paths relative to ``root``, with ``/``, sorted), or only those below the folder
    ``under`` (relative to ``root``). Caches (``__pycache__``) are skipped."""
    out = []
    for pkg in PACKAGES:
        base = root / pkg
        if not base.is_dir():
            continue
        for path in base.rglob("*.py"):
            if "__pycache__" in path.parts:
                continue
            rel = path.relative_to(root).as_posix()
            if under is None or rel.startswith(under.rstrip("/") + "/"):
                out.append(rel)
    return sorted(out)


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


def candidates(root: Path, under: str | None = None) -> list[tuple]:
    """Every mutation point of the :func:`targets` under ``root``, in file and tree order.

    Each is ``(file, line, col0, col1, kind, (old, new))``: the token lies in
    ``line[col0:col1]``; ``kind`` is ``"cmp"``, ``"bin"`` or ``"const"``.
    """
    out = []
    for rel in targets(root, under):
        out.extend(file_candidates(root, rel))
    return out


def file_candidates(root: Path, rel: str) -> list[tuple]:
    """The mutation points of the one file ``rel`` under ``root`` (see :func:`candidates`)."""
    out = []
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
    ls.add_argument("--root", type=Path, default=ROOT)
    ls.add_argument("--under", default=None,
                    help="draw only from the files below this folder (e.g. airship_gym/envs)")
    apply = sub.add_parser("apply", help="apply one mutation point in a copy of the tree")
    apply.add_argument("tree", type=Path)
    apply.add_argument("point", help='JSON: ["file", line, col0, col1, kind]')
    args = ap.parse_args(argv)
    if args.cmd == "list":
        if args.n < 1:
            ap.error(f"-n must be >= 1, got {args.n}")
        if not targets(args.root, args.under):
            ap.error(f"no source files of {', '.join(PACKAGES)} under {args.root}"
                     + (f" below {args.under!r}" if args.under else ""))
        cands = candidates(args.root, args.under)
        random.Random(args.seed).shuffle(cands)
        for c in cands[:args.n]:
            line = (args.root / c[0]).read_text().splitlines()[c[1] - 1]
            new = mutate_line(line, c)
            print(json.dumps({"point": list(c[:5]), "old": line.strip(),
                              "new": None if new is None else new.strip()}))
        print(f"{len(cands)} candidates in {len(targets(args.root, args.under))} files",
              file=sys.stderr)
        return 0
    try:
        point = json.loads(args.point)
    except json.JSONDecodeError as exc:
        ap.error(f"point must be JSON, got {args.point!r} ({exc})")
    rel = point[0] if isinstance(point, list) and point and isinstance(point[0], str) else None
    in_tree = rel is not None and rel in targets(args.tree)
    for c in file_candidates(args.tree, rel) if in_tree else []:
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
