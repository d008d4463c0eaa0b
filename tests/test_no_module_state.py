"""No hidden process-wide state in rigc: nothing at module level is changed after import.

Module-level tables (CHANNELS, the registry's KINDS, the expression opcodes) are
constants: built at import, read afterwards. What would make them state is code that
changes them later, so the scan reads every module with `ast` and fails on

* a `global` statement (rebinding a module name from a function), and
* a function or method that mutates a module-level name: item or attribute assignment
  (`NAME[k] = v`, `NAME.x = v`), `del NAME[k]`, augmented assignment, or a call of a
  mutating method (`NAME.append(...)`, `.update`, `.setdefault`, `.pop`, `.clear`, ...);
* a class attribute holding a mutable container (`_memory: dict = {}`), which every
  instance shares.

A memo that must live for the process (the root Spec model, a farm worker's programs)
uses functools.lru_cache with a bound, which this scan does not flag on purpose: it is
declared where it is used and bounded.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "rigc"
MUTATORS = {"append", "extend", "insert", "update", "setdefault", "pop", "popitem", "clear",
            "remove", "discard", "add", "sort", "reverse", "move_to_end", "appendleft"}
CONTAINERS = (ast.Dict, ast.List, ast.Set, ast.DictComp, ast.ListComp, ast.SetComp)
CONTAINER_CALLS = {"dict", "list", "set", "defaultdict", "OrderedDict", "deque", "Counter"}


def _module_names(tree: ast.Module) -> set[str]:
    """Names bound at module level by assignment (not functions, classes or imports)."""
    names = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else \
            [node.target] if isinstance(node, (ast.AnnAssign, ast.AugAssign)) else []
        for target in targets:
            names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
    return names


def _root(node: ast.AST) -> str | None:
    """`A` of A, A[k], A.b, A[k].b ... (None if it does not start at a plain name)."""
    while isinstance(node, (ast.Subscript, ast.Attribute)):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def _is_container(value: ast.AST | None) -> bool:
    return isinstance(value, CONTAINERS) or (
        isinstance(value, ast.Call) and isinstance(value.func, ast.Name)
        and value.func.id in CONTAINER_CALLS)


def _local_names(fn: ast.AST) -> set[str]:
    """Names a function binds itself (arguments, assignments): these shadow module names."""
    args = fn.args
    names = {a.arg for a in args.args + args.kwonlyargs + args.posonlyargs}
    names |= {a.arg for a in (args.vararg, args.kwarg) if a is not None}
    for node in ast.walk(fn):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
    return names


def findings(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    module = _module_names(tree)
    found = []

    where = path.relative_to(PACKAGE.parent) if PACKAGE in path.parents else path.name

    def hit(node: ast.AST, what: str) -> None:
        found.append(f"{where}:{node.lineno}: {what}")

    for fn in ast.walk(tree):
        if isinstance(fn, ast.ClassDef):
            for node in fn.body:
                value = node.value if isinstance(node, (ast.Assign, ast.AnnAssign)) else None
                if _is_container(value):
                    hit(node, f"class {fn.name} shares a mutable container between instances")
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        shared = module - _local_names(fn)
        for node in ast.walk(fn):
            if isinstance(node, ast.Global):
                hit(node, f"global {', '.join(node.names)}")
            targets = []
            if isinstance(node, (ast.Assign, ast.Delete)):
                targets = node.targets
            elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
                targets = [node.target]
            for target in targets:
                if isinstance(target, (ast.Subscript, ast.Attribute)) and _root(target) in shared:
                    hit(node, f"{fn.name}() changes module-level {_root(target)}")
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr in MUTATORS and _root(node.func.value) in shared:
                hit(node, f"{fn.name}() calls {_root(node.func.value)}.{node.func.attr}()")
    return list(dict.fromkeys(found))  # a nested function is walked twice


def test_no_module_level_state_is_changed_after_import():
    found = [f for path in sorted(PACKAGE.rglob("*.py")) for f in findings(path)]
    assert found == []


def test_the_scan_finds_what_it_looks_for(tmp_path):
    """The scan on a module with each kind of hidden state it must catch (and constants
    and local shadows it must not)."""
    sample = tmp_path / "sample.py"
    sample.write_text(
        "CACHE = {}\nDEFAULT = None\nTABLE = {'a': 1}\nITEMS = []\n"
        "def put(k, v):\n    CACHE[k] = v\n"
        "def choose(v):\n    global DEFAULT\n    DEFAULT = v\n"
        "def grow(x):\n    ITEMS.append(x)\n"
        "def read(k):\n    return TABLE[k]\n"
        "def shadow():\n    ITEMS = []\n    ITEMS.append(1)\n    return ITEMS\n"
        "class Memo:\n    _memory: dict = {}\n    LIMIT = 4\n")
    assert sorted(findings(sample), key=lambda f: int(f.split(":")[1])) == [
        "sample.py:6: put() changes module-level CACHE",
        "sample.py:8: global DEFAULT",
        "sample.py:11: grow() calls ITEMS.append()",
        "sample.py:19: class Memo shares a mutable container between instances"]
