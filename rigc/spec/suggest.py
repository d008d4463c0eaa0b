"""Hints for refused input: 'did you mean' for a misspelt key at any depth, and
the likely fix for a value of the wrong type.

Pydantic reports an unknown key by its location (`loc`), e.g.
`('deformers', 0, 'skinCluster', 'maxInfluence')`, but not by the model that
refused it. `accepted_keys` follows that location through the spec model's
type annotations (lists, dicts, optionals, unions and the `type`-tagged
unions of node kinds) to the model that holds the key, and returns the keys
that model accepts; `did_you_mean` turns the closest of them into a hint.

`value_hint` reads one pydantic error: a number-shaped string such as `1e-4`
is YAML 1.1's reading of an exponent without a dot, and a scalar where a list
belongs wants brackets.
"""

from __future__ import annotations

import difflib
import re
import types
import typing
from typing import Any, Literal

from pydantic import BaseModel

_EXPONENT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")
_NUMBER_TYPES = ("float_type", "int_type", "float_parsing", "int_parsing", "int_from_float")


def did_you_mean(model: type[BaseModel], loc: tuple, key: Any) -> str:
    """' (did you mean 'K'?)' for the accepted key closest to `key` at `loc`, or ''."""
    names = accepted_keys(model, loc)
    close = difflib.get_close_matches(str(key), names, n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def value_hint(error: dict) -> str:
    """The fix for one pydantic error (from `errors()`), as text to append, or ''."""
    value, kind = error.get("input"), error.get("type")
    exponent_text = isinstance(value, str) and bool(_EXPONENT.fullmatch(value.strip()))
    if kind in _NUMBER_TYPES and exponent_text:
        if kind.startswith("int"):
            number = float(value)
            fix = f"write {int(number)}" if number.is_integer() and abs(number) < 1e15 else \
                "write the integer in digits"
            return f" (YAML 1.1 reads '{value}' as text; {fix})"
        mantissa, _, exponent = value.strip().lower().partition("e")
        dotted = mantissa + ("" if "." in mantissa else ".0") + "e" + exponent
        return (f" (YAML 1.1 reads '{value}' as text: write exponents with a dot, "
                f"{dotted})")
    if kind in ("list_type", "tuple_type") and isinstance(value, (str, int, float, bool)) \
            and not exponent_text:  # a number written as text: the number hint says it
        shown = value if isinstance(value, str) else _scalar_text(value)
        return f" (write a list: [{shown}])" if kind == "list_type" else \
            f" (write a list: [{shown}, ...])"
    return ""


def _scalar_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def accepted_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """The field names of the model found at pydantic location `loc` ([] if none is)."""
    found = _follow(model, tuple(loc))
    return list(found.model_fields) if found is not None else []


def _follow(annotation: Any, loc: tuple) -> type[BaseModel] | None:
    annotation = _unwrap(annotation)
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        return _follow_union(args, loc)
    if not loc:
        return annotation if _is_model(annotation) else None
    comp, rest = loc[0], loc[1:]
    if _is_model(annotation):
        field = annotation.model_fields.get(comp) if isinstance(comp, str) else None
        return _follow(field.annotation, rest) if field is not None else None
    if origin in (list, tuple) and isinstance(comp, int) and args:
        return _follow(args[0], rest)
    if origin is dict and len(args) == 2:
        return _follow(args[1], rest)
    return None


def _follow_union(branches: tuple, loc: tuple) -> type[BaseModel] | None:
    """A union's branch is named in `loc` by its tag or type name; a lone model needs none."""
    branches = tuple(_unwrap(b) for b in branches if b is not type(None))
    if loc:
        for b in branches:
            if loc[0] in _labels(b):
                return _follow(b, loc[1:])
    models = [b for b in branches if _is_model(b)]
    if len(models) == 1:
        return _follow(models[0], loc)
    return None


def _labels(branch: Any) -> set[str]:
    """How pydantic names a union branch in a location: its `type` tag or its type's name."""
    labels = {getattr(branch, "__name__", ""), str(branch)}
    if _is_model(branch) and "type" in branch.model_fields:
        tag = branch.model_fields["type"].annotation
        if typing.get_origin(tag) is Literal:
            labels.update(str(v) for v in typing.get_args(tag))
    return labels


def _unwrap(annotation: Any) -> Any:
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)
