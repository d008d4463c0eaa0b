"""The spec's header model and the translation of pydantic's errors.

Pydantic's errors are turned into located SpecErrors: `file:line:col`, the
item's name and the dotted path of the attribute. The root Spec model is
assembled from the registered node kinds in rigc.compile.spec_model (above
both this layer and the node kinds: spec models never import node modules).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, ValidationError, field_validator

from rigc.bounds import parse_frame_range
from rigc.errors import SpecError
from rigc.spec.base import Frame, Identifier, StrictModel
from rigc.spec.loader import Document
from rigc.spec.suggest import did_you_mean, value_hint

class GoldenTests(StrictModel):
    frames: list[Frame] = Field(min_length=1)
    atol: float = Field(1e-4, gt=0)


class TestsSpec(StrictModel):
    golden: GoldenTests | None = None


class Header(StrictModel):
    rigc: Literal[1]
    name: Identifier
    description: str | None = None
    units: Literal["cm", "m"] = "cm"
    fps: float = Field(24.0, ge=0.01, le=10000)  # sane time steps for simulation
    frames: str = "1:24"
    tests: TestsSpec = Field(default_factory=TestsSpec)

    @field_validator("frames")
    @classmethod
    def _range(cls, value: str) -> str:
        parse_frame_range(value)
        return value


def located_error(exc: ValidationError, doc: Document, model) -> SpecError:
    """A pydantic error on `doc`'s data as a SpecError at its place in the file;
    `model` is the root model validated (what a misspelt key's suggestion is read from)."""
    found: list[tuple[str, Any]] = []
    seen = set()
    for err in exc.errors(include_url=False):
        kind = err["type"]
        if kind in ("extra_forbidden", "missing") and err["loc"]:
            path, _ = _walk(doc.data, err["loc"][:-1])
            tail = err["loc"][-1]
        else:
            path, tail = _walk(doc.data, err["loc"])
        if kind == "extra_forbidden":
            message = f"unknown key '{tail}'" + did_you_mean(model, err["loc"][:-1], tail)
            mark = doc.mark(path + (tail,), key=True)
        elif kind == "missing":
            message = f"missing required field '{tail}'"
            mark = doc.mark(path)
        else:
            if tail is not None:
                path = path + (tail,)
            message = err["msg"].replace("Value error, ", "").replace(
                "a valid tuple", "a valid list") + value_hint(err)
            mark = doc.mark(path)
        where = _describe(doc.data, path)
        text = f"{where}: {message}" if where else message
        if (text, mark) not in seen:
            seen.add((text, mark))
            found.append((text, mark))
    first, *more = found[:20]
    return SpecError(first[0], first[1], more=tuple(more))


def _walk(data, loc) -> tuple[tuple, Any]:
    """Follow pydantic's loc through the data, skipping union-branch labels."""
    path: list = []
    cur = data
    loc = list(loc)
    for i, comp in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(cur, dict) and isinstance(comp, str) and comp in cur:
            path.append(comp)
            cur = cur[comp]
        elif isinstance(cur, list) and isinstance(comp, int) and 0 <= comp < len(cur):
            path.append(comp)
            cur = cur[comp]
        elif last and isinstance(comp, (str, int)) and isinstance(cur, dict):
            return tuple(path), comp
        # else: a union branch label or tag: skip it
    return tuple(path), None


def _describe(data, path: tuple) -> str:
    """'joints[1] (elbow).translate' — names the node and the attribute."""
    out = ""
    cur = data
    for comp in path:
        if isinstance(comp, int):
            out += f"[{comp}]"
            cur = cur[comp] if isinstance(cur, list) and comp < len(cur) else None
            if isinstance(cur, dict) and isinstance(cur.get("name"), str):
                out += f" ({_printable(cur['name'])})"
        else:
            out += ("." if out else "") + _printable(str(comp))
            cur = cur.get(comp) if isinstance(cur, dict) else None
    return out


def _printable(text: str) -> str:
    """A name as one line of text: 'b\\n', not a line break inside the message."""
    return text if text.isprintable() else repr(text)[1:-1]
