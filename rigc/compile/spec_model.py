"""The root Spec model, assembled from the registered node kinds, and validation.

It lives above both the spec models (rigc.spec: the header, the loader, the error
translation) and the node kinds (rigc.nodes: each kind's item model), so neither
imports the other: a new kind adds its model to the registry, and this module picks
it up.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated, Any, Union

from pydantic import Field, ValidationError, create_model

from rigc.errors import SpecError
from rigc.nodes import registry
from rigc.spec.loader import Document
from rigc.spec.schema import Header, located_error


@lru_cache(maxsize=1)
def spec_model():
    """(Spec model, kinds, sections): the header plus one field per registry section.

    Built once per process (pydantic model creation takes ~0.1 s); the registry is
    a fixed list, so the result never changes."""
    kinds, sections = registry.load()
    fields: dict[str, Any] = {}
    by_section: dict[str, list] = {}
    for k in kinds:
        by_section.setdefault(k.section, []).append(k)
    for name, ks in by_section.items():
        if len(ks) == 1:
            item = ks[0].model
        else:
            item = Annotated[Union[tuple(k.model for k in ks)], Field(discriminator="type")]
        fields[name] = (list[item], Field(default_factory=list))
    for s in sections:
        fields[s.name] = (s.annotation, Field(default_factory=s.default))
    return create_model("Spec", __base__=Header, **fields), kinds, sections


def validate(doc: Document):
    """Plain data -> frozen Spec, with every error located in the file."""
    if not isinstance(doc.data, dict):
        got = type(doc.data).__name__
        raise SpecError(f"a spec must be a mapping of sections (got a {got})", doc.mark(()))
    model, kinds, _ = spec_model()
    try:
        spec = model.model_validate(doc.data)
    except ValidationError as exc:
        raise located_error(exc, doc, model) from None
    for k in kinds:
        for i, item in enumerate(getattr(spec, k.section)):
            item._path = (k.section, i)
    return spec
