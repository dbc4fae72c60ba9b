#!/usr/bin/env python3
"""Checks the code's structure against docs/architecture.md, and prints what breaks it:

- the module graph of src/ (every import between our modules, at any level) has no cycle;
- an import inside a function is of a third-party module only (a heavy optional
  dependency, e.g. dask, loaded where it is used), never of one of ours;
- no module imports a private name (``_x``) from another of ours;
- no file in src/ is over MAX_FILE lines, no function over MAX_FUNCTION.

Usage:  python3 scripts/check_structure.py      (exit status 1 if anything breaks it)
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
MAX_FILE, MAX_FUNCTION = 500, 80


def modules() -> dict[str, Path]:
    """Every module of ours (not tests): dotted name -> file."""
    found = {}
    for package in sorted(p for p in SRC.iterdir() if (p / p.name / "__init__.py").is_file()):
        for path in sorted((package / package.name).rglob("*.py")):
            parts = path.relative_to(package).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def imported(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The dotted names an import statement loads (relative ones resolved)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = module if is_package else module.rpartition(".")[0]
    for _ in range(max(node.level - 1, 0)):
        base = base.rpartition(".")[0]
    root = ".".join(p for p in (base if node.level else "", node.module or "") if p)
    return [root] + [f"{root}.{alias.name}" for alias in node.names]


def ours(name: str, known: dict[str, Path]) -> str | None:
    """The module of ours that ``name`` is or lies in, if any."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def scan(known: dict[str, Path]) -> tuple[dict[str, set[str]], list[str]]:
    """(the module graph, the problems found in single files)."""
    graph: dict[str, set[str]] = {name: set() for name in known}
    problems = []
    for name, path in known.items():
        text = path.read_text()
        if text.count("\n") > MAX_FILE:
            problems.append(f"{path.relative_to(ROOT)}: {text.count(chr(10))} lines "
                            f"(at most {MAX_FILE})")
        tree = ast.parse(text, str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION:
                    problems.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.name} is "
                                    f"{length} lines (at most {MAX_FUNCTION})")
                for inner in ast.walk(node):
                    if isinstance(inner, (ast.Import, ast.ImportFrom)):
                        local = [m for m in imported(inner, name, path.name == "__init__.py")
                                 if ours(m, known)]
                        if local:
                            problems.append(f"{path.relative_to(ROOT)}:{inner.lineno}: "
                                            f"{node.name} imports {local[0]} inside a function")
            if isinstance(node, ast.ImportFrom) and ours(node.module or "", known):
                private = [a.name for a in node.names if a.name.startswith("_")]
                if private:
                    problems.append(f"{path.relative_to(ROOT)}:{node.lineno}: imports the "
                                    f"private name {private[0]} from {node.module}")
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in imported(node, name, path.name == "__init__.py"):
                    module = ours(target, known)
                    if module and module != name:
                        graph[name].add(module)
    return graph, problems


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(10_000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def main() -> int:
    known = modules()
    graph, problems = scan(known)
    # A package's __init__ may gather its modules; a module importing its own package's
    # name is not a cycle of code.
    for name in graph:
        graph[name] = {m for m in graph[name] if not name.startswith(m + ".")}
    problems += [f"import cycle: {' <-> '.join(c)}" for c in cycles(graph)]
    for problem in problems:
        print(problem)
    print(f"{len(known)} modules, {sum(map(len, graph.values()))} imports between them: "
          f"{len(problems) or 'no'} problem{'s' if len(problems) != 1 else ''}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
