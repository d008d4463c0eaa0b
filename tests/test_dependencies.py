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


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports() -> tuple[set[str], set[str]]:
    """(top-level packages imported at module level, those imported only in functions).

    A rigc module that rigc itself imports only inside functions (a lazily loaded kernel
    module such as rigc.kernels.strands_jit, whose numba decorators need numba at its
    module level so that numba's disk cache keeps them) runs its module-level imports only
    when that function runs: they count as imports inside functions."""
    trees = {_module_name(p): ast.parse(p.read_text(), str(p)) for p in (ROOT / "rigc").rglob("*.py")}
    eager_rigc, lazy_rigc = set(), set()
    for tree in trees.values():
        module_level = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            (eager_rigc if id(node) in module_level else lazy_rigc).update(
                n for n in names if n.split(".")[0] == "rigc")
    lazy_modules = (lazy_rigc - eager_rigc) & set(trees)
    top, inner = set(), set()
    for name, tree in trees.items():
        module_level = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module]
            else:
                continue
            for imported in names:
                root = imported.split(".")[0]
                if root == "rigc" or root in sys.stdlib_module_names or root == "__future__":
                    continue
                eager = id(node) in module_level and name not in lazy_modules
                (top if eager else inner).add(root)
    return top, inner - top


def test_a_lazily_imported_kernel_module_counts_as_optional():
    """rigc.kernels.strands_jit imports numba at module level, and only
    rigc.kernels.strands_fast imports it, inside a function: numba stays optional."""
    top, inner = _imports()
    assert "numba" in inner and "numba" not in top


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
