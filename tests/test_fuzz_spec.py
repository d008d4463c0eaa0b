"""Mutated specs only ever fail with rigc's own errors, in bounded time.

Every shipped spec (specs/*.yaml) is parsed to plain data with rigc's loader,
then mutated by hypothesis: keys and items deleted, duplicated, retyped,
re-nested, renamed; numbers flipped to extremes; lists and mappings swapped;
references renamed; strings (expressions included) cut, doubled and spliced.
The mutant is dumped back to YAML, compiled and, when it compiles, one frame
is evaluated. Whatever happens, only a RigcError may escape (a clean compile
is fine too). Random and mutated expression text on its own is fuzzed in
tests/test_expr_props.py.
"""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigc.compile.compiler import compile_file
from rigc.errors import RigcError
from rigc.spec.loader import load_yaml_file

SPECS = sorted((Path(__file__).resolve().parent.parent / "specs").glob("*.yaml"))
SETTINGS = settings(max_examples=300, deadline=10_000, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# beyond the loader's limit (1e12 in magnitude), at it, and small or awkward inside it
EXTREMES = [0, -1, 1, 0.0, -0.0, 1e308, -1e308, 10**30, 2**63, -(2**63), 10**400, 1e12, -1e12,
            999_999_999_999, 5e-324, 1e-300, 1e-12, 360.0, -720.5, 256, 257]
ODD_STRINGS = ["", "a", "a.b", "a.b.c", "x.rotateX", "_", "1abc", "../escape.obj",
               "/etc/passwd", "missing.obj", "w.npz", "1:0", "0:1000000", "1:1", "auto",
               "linear", "xyz", "skinCluster", "orient", "cycle", "é", "a" * 300]
ODD_VALUES = [None, True, False, [], {}, [[]], {"": None}, [1, 2], [1, 2, 3], [[1, 0], [2, 1]],
              {"keys": [[1, 0]]}, "frame", "a.rotateX = 1;"]


class _NoAliases(yaml.SafeDumper):
    """Dump shared sub-objects twice instead of as anchors (the loader rejects anchors)."""

    def ignore_aliases(self, data) -> bool:
        return True


def _paths(data, prefix=()) -> list[tuple]:
    """Every path into the data (keys and indices), parents before children."""
    out = [prefix]
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, prefix + (i,))
    return out


def _names(data) -> list[str]:
    """Strings that look like references: every string value in the document."""
    found = []
    stack = [data]
    while stack:
        cur = stack.pop()
        if isinstance(cur, dict):
            stack += list(cur.values())
        elif isinstance(cur, list):
            stack += cur
        elif isinstance(cur, str) and len(cur) < 40:
            found.append(cur)
    return sorted(set(found)) or ["a"]


def _get(data, path):
    for p in path:
        data = data[p]
    return data


def _text_mutation(text: str, draw) -> str:
    at = draw(st.integers(0, len(text)))
    n = draw(st.integers(1, 12))
    kind = draw(st.sampled_from(["cut", "double", "splice"]))
    if kind == "cut":
        return text[:at] + text[at + n:]
    if kind == "double":
        return text[:at] + text[at:at + n] * 2 + text[at + n:]
    token = draw(st.sampled_from(["(", ")", ";", "\n", ".", "=", "*", "1e999", "-", "sine(",
                                  "frame", "$", "//", "#", "?", ":", "'", "\t", "é"]))
    return text[:at] + token + text[at:]


def _new_value(old, names: list[str], draw):
    """A replacement for `old`: an extreme, another type, a re-nesting or a swap."""
    how = draw(st.sampled_from(["extreme", "string", "name", "odd", "wrap_list", "wrap_map",
                                "swap", "unwrap", "text"]))
    if how == "extreme":
        return draw(st.sampled_from(EXTREMES))
    if how == "string":
        return draw(st.sampled_from(ODD_STRINGS))
    if how == "name":
        return draw(st.sampled_from(names))
    if how == "odd":
        return copy.deepcopy(draw(st.sampled_from(ODD_VALUES)))
    if how == "wrap_list":
        return [old]
    if how == "wrap_map":
        return {draw(st.sampled_from(names)): old}
    if how == "swap":
        if isinstance(old, list):
            return {str(i): v for i, v in enumerate(old)}
        if isinstance(old, dict):
            return list(old.values()) if draw(st.booleans()) else [[k, v] for k, v in old.items()]
        return {str(old): None}
    if how == "unwrap" and isinstance(old, (list, dict)) and old:
        values = list(old.values()) if isinstance(old, dict) else old
        return values[draw(st.integers(0, len(values) - 1))]
    if how == "text" and isinstance(old, str):
        return _text_mutation(old, draw)
    if isinstance(old, bool) or not isinstance(old, (int, float)):
        return draw(st.sampled_from(EXTREMES))
    huge = 10**300 if isinstance(old, int) else 1e300  # an int times 1e300 can overflow
    return -old if draw(st.booleans()) else old * huge


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _mutate(data, draw) -> None:
    """One mutation, in place, somewhere below the root.

    The kind is drawn first and the place among those it fits, so that
    type-keeping mutations (numbers to extremes, references renamed) reach the
    compiler and the evaluator instead of stopping at the schema.
    """
    op = draw(st.sampled_from(["number", "number", "number", "reference", "reference", "text",
                               "delete", "duplicate", "retype", "rename_key"]))
    paths = _paths(data)[1:]
    fits = {
        "number": lambda v: _is_number(v),
        "reference": lambda v: isinstance(v, str),
        "text": lambda v: isinstance(v, str),
    }.get(op, lambda v: True)
    if op == "rename_key":
        paths = [p for p in paths if isinstance(p[-1], str)]
    else:
        paths = [p for p in paths if fits(_get(data, p)) and p != ("rigc",)]
    if not paths:
        return
    path = draw(st.sampled_from(paths))
    parent, last = _get(data, path[:-1]), path[-1]
    names = _names(data)
    if op == "number":
        old = parent[last]
        if isinstance(old, float):
            pool = [x for x in EXTREMES if isinstance(x, float)] + [-old, old * 2, old + 1e-9]
        else:
            pool = EXTREMES + [-old, old * 2, old + 1]
        parent[last] = draw(st.sampled_from(pool))
    elif op == "reference":
        old = parent[last]
        parent[last] = draw(st.sampled_from(names + [old + "_", old[:-1], old.upper()]))
    elif op == "text":
        parent[last] = _text_mutation(parent[last], draw)
    elif op == "delete":
        del parent[last]
    elif op == "duplicate":
        if isinstance(parent, list):
            parent.insert(last, copy.deepcopy(parent[last]))
        else:
            parent[draw(st.sampled_from(names + ["extra", "joints", "meshes", "name"]))] = \
                copy.deepcopy(parent[last])
    elif op == "rename_key":
        value = parent.pop(last)
        new = draw(st.sampled_from([last + "s", last[:-1], last.upper(), "x." + last, "", "1"]
                                   + names))
        parent[new] = value
    else:
        parent[last] = _new_value(parent[last], names, draw)


@pytest.fixture(scope="module")
def shipped():
    """The shipped specs as plain data (compiling each once warms imports for the deadline)."""
    out = []
    for path in SPECS:
        try:
            compile_file(path).evaluate([1])
        except RigcError:
            pass
        out.append((path.name, load_yaml_file(path).data))
    return out


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """Where mutants are written, beside copies of the files the shipped specs reference."""
    out = tmp_path_factory.mktemp("fuzz_spec")
    for f in SPECS[0].parent.iterdir():
        if f.is_file() and f.suffix not in (".yaml", ".py"):
            shutil.copy(f, out / f.name)
    return out


def compile_and_evaluate(path: Path) -> None:
    """Compile, then evaluate one frame; only RigcError may escape."""
    try:
        program = compile_file(path)
    except RigcError:
        return
    try:
        program.evaluate([1])
    except RigcError:
        pass


@pytest.mark.slow  # 300 mutated specs each: 8-16 s; CI's slow step runs it
@SETTINGS
@given(data=st.data())
def test_mutated_specs_only_raise_rigc_errors(shipped, folder, data):
    name, base = data.draw(st.sampled_from(shipped), label="spec")
    spec = copy.deepcopy(base)
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        _mutate(spec, data.draw)
    text = yaml.dump(spec, Dumper=_NoAliases, sort_keys=False, allow_unicode=True)
    path = folder / name
    path.write_text(text, encoding="utf-8")
    compile_and_evaluate(path)


@pytest.mark.slow  # 300 mutated specs each: 8-16 s; CI's slow step runs it
@SETTINGS
@given(data=st.data())
def test_mutated_spec_text_only_raises_rigc_errors(shipped, folder, data):
    """The same at the text level: the YAML itself cut, doubled and spliced."""
    name, base = data.draw(st.sampled_from(shipped), label="spec")
    text = yaml.dump(base, Dumper=_NoAliases, sort_keys=False, allow_unicode=True)
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        text = _text_mutation(text, data.draw)
    path = folder / name
    path.write_text(text, encoding="utf-8")
    compile_and_evaluate(path)
