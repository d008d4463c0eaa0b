"""One name, one meaning: no two classes in rigc share a name.

Two classes of one name are two meanings of one word for the next reader, and for
pydantic two models of one name are qualified in the editor schema by their module
(`rigc__nodes__constraints__OrientSpec`) and the spec reference cannot find them. The
scan reads every class definition with `ast`, nested ones included.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "rigc"


def class_names(root: Path) -> dict[str, list[str]]:
    """Class name -> every 'path:line' that defines it."""
    found = defaultdict(list)
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ClassDef):
                found[node.name].append(f"{path.relative_to(root.parent)}:{node.lineno}")
    return found


def test_every_class_name_is_defined_once():
    assert {name: where for name, where in class_names(PACKAGE).items() if len(where) > 1} == {}


def test_the_scan_sees_nested_and_repeated_classes(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("class Curve:\n    class Inner:\n        pass\n")
    (pkg / "b.py").write_text("def f():\n    class Curve:\n        pass\n")
    found = class_names(pkg)
    assert found["Curve"] == ["pkg/a.py:1", "pkg/b.py:2"] and found["Inner"] == ["pkg/a.py:2"]
