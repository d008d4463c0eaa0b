"""Building blocks shared by every spec model (pydantic only; no numpy)."""

from __future__ import annotations

import re
from typing import Annotated

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, PrivateAttr

from rigc.bounds import MAX_FRAMES

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # always fullmatch: `$` would pass "b\n"


class StrictModel(BaseModel):
    """Frozen, strict, and a misspelt key is an error (never silently dropped)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
    _path: tuple = PrivateAttr(default=())  # where in the document this came from


def _identifier(value: str) -> str:
    if not _IDENT.fullmatch(value):
        raise ValueError(f"{value!r} is not a valid name (letters, digits and '_', "
                         "not starting with a digit)")
    return value


def _address(value: str) -> str:
    parts = value.split(".")
    if len(parts) != 2 or not all(_IDENT.fullmatch(p) for p in parts):
        raise ValueError(f"{value!r} is not an attribute address 'node.attribute'")
    return value


# The patterns are for the editor schema (rigc schema) only; the validators above decide.
_NAME_PATTERN = _IDENT.pattern
Identifier = Annotated[str, AfterValidator(_identifier),
                       Field(json_schema_extra={"pattern": f"^{_NAME_PATTERN}$"})]
AttrAddress = Annotated[str, AfterValidator(_address),
                        Field(json_schema_extra={"pattern": f"^{_NAME_PATTERN}\\.{_NAME_PATTERN}$"})]

_PATTERN = re.compile(r"[A-Za-z0-9_*?\[\]!-]+")


def _name_pattern(value: str) -> str:
    if any(c in value for c in "*?["):
        if not _PATTERN.fullmatch(value):
            raise ValueError(f"{value!r} is not a valid name pattern (name characters and the "
                             "wildcards * ? [...])")
        return value
    return _identifier(value)


# A node name, or an fnmatch pattern (`arm_*`, `twist_?`, `sh_[1-3]`) expanded by
# Builder.expand_names to the nodes it matches
NamePattern = Annotated[str, AfterValidator(_name_pattern),
                        Field(json_schema_extra={"pattern": r"^[A-Za-z0-9_*?\[\]!-]+$"})]


def _list_to_tuple(value):
    """YAML gives lists; strict pydantic wants tuples for fixed-size vectors."""
    return tuple(value) if isinstance(value, list) else value


Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_list_to_tuple)]
Frame = Annotated[float, Field(ge=-MAX_FRAMES, le=MAX_FRAMES)]  # as frame ranges are bounded
Vec2 = Annotated[tuple[float, float], BeforeValidator(_list_to_tuple)]
Int2 = Annotated[tuple[int, int], BeforeValidator(_list_to_tuple)]
PositiveInt = Annotated[int, Field(ge=1)]

ROTATE_ORDERS = ("xyz", "yzx", "zxy", "xzy", "yxz", "zyx")

# a transform's channel attributes, long names per vector, and each vector's short prefix
# (the spec's vocabulary: the mirror, the hierarchy and the node kinds read them)
CHANNELS = {
    "translate": ("translateX", "translateY", "translateZ"),
    "rotate": ("rotateX", "rotateY", "rotateZ"),
    "scale": ("scaleX", "scaleY", "scaleZ"),
    "rotateAxis": ("rotateAxisX", "rotateAxisY", "rotateAxisZ"),
    "jointOrient": ("jointOrientX", "jointOrientY", "jointOrientZ"),
}
SHORT = {"translate": "t", "rotate": "r", "scale": "s", "rotateAxis": "ra", "jointOrient": "jo"}
