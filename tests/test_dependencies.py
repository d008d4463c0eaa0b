"""What rigc imports matches what pyproject.toml declares.

* every third-party package rigc imports at module level is a runtime dependency (an
  import that runs with `import rigc...` must be installed with rigc);
* every package it imports only inside functions is a runtime dependency or in an extra
  (optional features: interchange, fast, dask);
* every runtime dependency is imported by rigc somewhere: a package that only the tests
  use belongs in the `test` extra (trimesh was one).

Imports are read with `ast`; import names are mapped to distributions by
importlib.metadata, so this needs the test extra installed (it is, to run the tests).
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib.metadata import packages_distributions
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _names(requirements: list[str]) -> set[str]:
    """Distribution names a requirement list installs: 'dask[distributed]>=1' -> dask,
    distributed (the extra named after the package it pulls in)."""
    out = set()
    for req in requirements:
        m = re.match(r"\s*([A-Za-z0-9_.-]+)(?:\[([^\]]*)\])?", req)
        out.add(m.group(1).lower())
        out |= {e.strip().lower() for e in (m.group(2) or "").split(",") if e.strip()}
    return out


def _imports() -> tuple[set[str], set[str]]:
    """(top-level packages imported at module level, those imported only in functions)."""
    top, inner = set(), set()
    for path in (ROOT / "rigc").rglob("*.py"):
        tree = ast.parse(path.read_text(), str(path))
        module_level = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module]
            else:
                continue
            for name in names:
                root = name.split(".")[0]
                if root == "rigc" or root in sys.stdlib_module_names or root == "__future__":
                    continue
                (top if id(node) in module_level else inner).add(root)
    return top, inner - top


def _distributions(imports: set[str]) -> dict[str, set[str]]:
    known = packages_distributions()
    return {name: {d.lower() for d in known.get(name, [name])} for name in imports}


def test_imports_and_declared_dependencies_agree():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    runtime = _names(project["dependencies"])
    extras = {name: _names(reqs) for name, reqs in project["optional-dependencies"].items()}
    optional = set().union(*(v for k, v in extras.items() if k != "test"))
    top, inner = _imports()
    undeclared_top = {n for n, d in _distributions(top).items() if not d & runtime}
    undeclared_inner = {n for n, d in _distributions(inner).items()
                        if not d & (runtime | optional)}
    used = set().union(*_distributions(top | inner).values())
    assert undeclared_top == set()
    assert undeclared_inner == set()
    assert runtime - used == set(), "runtime dependencies rigc never imports"
    assert "trimesh" in extras["test"] and "trimesh" not in runtime
