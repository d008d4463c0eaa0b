"""The spec reference page (docs/reference/spec.md), generated from the Spec model.

Why: a hand-written key list drifts from the models the first time a key is
added. The docs build (docs/_hooks/spec_reference.py, an MkDocs hook) calls
`spec_reference_markdown()` and puts the result where the page says
`<!-- rigc:spec-reference -->`, so every key, type, default and limit shown
is the one pydantic enforces.

Input: the assembled Spec model (rigc.compile.spec_model.spec_model()). Output:
Markdown: the header, then one section per top-level key (a table per kind
for discriminated sections), then every nested object once, linked by
anchor.
"""

from __future__ import annotations

import json
from typing import Any

from rigc.editor.json_schema import GLOSSARY, HEADER_NOTES, source_schemas

_LIMITS = (("minimum", "≥"), ("exclusiveMinimum", ">"), ("maximum", "≤"),
           ("exclusiveMaximum", "<"), ("minItems", "items ≥"), ("maxItems", "items ≤"),
           ("minLength", "length ≥"), ("maxLength", "length ≤"))


def spec_reference_markdown(spec_model, header_keys: tuple[str, ...], kinds) -> str:
    """Markdown tables of every key of the spec (header, sections, nested objects).

    `kinds`: the registry's Kind entries (section, model, type), in registry order.
    """
    schema = spec_model.model_json_schema(ref_template="#/$defs/{model}")
    defs = schema.get("$defs", {})
    anchors = {name: _anchor(name) for name in defs}
    out = ["## Header", "",
           "The top-level keys of a spec file (an included part file has none of them).", ""]
    out += _table({k: schema["properties"][k] for k in header_keys},
                  set(schema.get("required", ())), anchors, HEADER_NOTES)
    by_section: dict[str, list] = {}
    for k in kinds:
        by_section.setdefault(k.section, []).append(k)
    for name, prop in schema["properties"].items():
        if name in header_keys:
            continue
        out += ["", f"## `{name}`", ""]
        ks = by_section.get(name)
        if not ks:  # a section with a shape of its own (animation, expressions)
            out += [f"Type: {_type(prop, anchors)}.", ""]
            continue
        for k in ks:
            model = defs[k.model.__name__] if k.model.__name__ in defs else None
            if model is None:
                continue
            title = f"### `{name}` item, `type: {k.type}`" if k.type else f"### `{name}` item"
            out += [title, ""]
            if model.get("description"):
                out += [_one_line(model["description"]), ""]
            out += _table(model.get("properties", {}), set(model.get("required", ())), anchors)
            out.append("")
    out += _source_format(spec_model)
    kind_models = {k.model.__name__ for k in kinds}
    nested = [n for n in defs if n not in kind_models]
    if nested:
        out += ["", "## Nested objects", ""]
        for name in sorted(nested, key=_display):
            d = defs[name]
            out += [f"### {_display(name)} {{#{anchors[name]}}}", ""]
            if d.get("description"):
                out += [_one_line(d["description"]), ""]
            if "properties" in d:
                out += _table(d["properties"], set(d.get("required", ())), anchors)
            else:
                out += [f"Type: {_type(d, anchors)}."]
            out.append("")
    return "\n".join(out) + "\n"


def _source_format(spec_model) -> list[str]:
    """Tables for include, instances, components and forEach, from the editor schema."""
    spec, _ = source_schemas(spec_model)
    defs = spec["$defs"]
    instance = defs["Instance"]["properties"]
    mirror = instance["mirror"]["anyOf"][1]["properties"]
    component = defs["Component"]["properties"]
    param = component["params"]["additionalProperties"]["properties"]
    loop = defs["Loop"]["properties"]
    out = ["", "## Source format: `include`, `components`, `instances`, `forEach`", "",
           "Expanded before validation (see [Components and mirroring](../guides/components.md)); "
           "`rigc build SPEC --expand` prints the result. Any value may also be a `${...}` "
           "template.", "", f"`include`: {_one_line(defs['Include']['description'])}.", ""]
    for title, props, required in (
            ("### An instance (`instances:` / `use:` items)", instance, {"component"}),
            ("### `mirror:` of an instance (or `mirror: true`)", mirror, set()),
            ("### A component (`components: {name: ...}`)", component, {"body"}),
            ("### A component parameter (`params: {name: ...}`)", param, {"type"}),
            ("### A loop (any list item)", loop, {"forEach"})):
        out += [title, ""] + _table(props, required, {}) + [""]
    return out


def _display(def_name: str) -> str:
    """'rigc__nodes__ik_spline__CurveSpec' -> 'CurveSpec (ik_spline)'."""
    if "__" in def_name:
        parts = def_name.split("__")
        return f"{parts[-1]} ({parts[-2]})"
    return def_name


def _anchor(def_name: str) -> str:
    return "obj-" + def_name.replace("__", "-").replace("_", "-").lower()


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _table(props: dict, required: set, anchors: dict, notes: dict = GLOSSARY) -> list[str]:
    rows = ["| key | type | default | limits | description |", "|---|---|---|---|---|"]
    for key, p in props.items():
        default = "**required**" if key in required else _default(p)
        note = p.get("description") or notes.get(key, "")
        rows.append(f"| `{key}` | {_type(p, anchors)} | {default} | {_limits(p)} | "
                    f"{_cell(note)} |")
    return rows


def _cell(text: str) -> str:
    return _one_line(text).replace("|", "\\|")


def _default(p: dict) -> str:
    if "default" not in p:
        return ""
    value = p["default"]
    if value is None:
        return "none"
    return f"`{json.dumps(value)}`"


def _limits(p: dict) -> str:
    found = []
    for schema in (p, *p.get("anyOf", ())):
        fixed = "prefixItems" in schema  # [x, y, z]: its length is already in the type
        found += [f"{sign} {_number(schema[key])}" for key, sign in _LIMITS
                  if key in schema and not (fixed and key.endswith("Items"))]
    return ", ".join(found)


def _number(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _type(p: dict, anchors: dict) -> str:
    """A short readable type: `number`, `[number, number, number]`, a link to an object."""
    if "$ref" in p:
        name = p["$ref"].rsplit("/", 1)[-1]
        if name == "Template":
            return "`${...}`"
        return f"[{_display(name)}](#{anchors[name]})" if name in anchors else name
    if "const" in p:
        return f"`{json.dumps(p['const'])}`"
    if "enum" in p:
        return " \\| ".join(f"`{v}`" for v in p["enum"])
    if "anyOf" in p or "oneOf" in p:
        branches = [b for b in p.get("anyOf", p.get("oneOf")) if b.get("type") != "null"]
        return " or ".join(_type(b, anchors) for b in branches)
    kind = p.get("type")
    if kind == "array":
        if "prefixItems" in p:
            return "[" + ", ".join(_type(x, anchors) for x in p["prefixItems"]) + "]"
        return f"list of {_type(p.get('items', {}), anchors)}"
    if kind == "object":
        for pattern, values in p.get("patternProperties", {}).items():  # keys: names, addresses
            keys = "node.attribute" if "\\." in pattern else "name"
            return f"map of {keys} → {_type(values, anchors)}"
        values = p.get("additionalProperties")
        if isinstance(values, dict):
            return f"map of {_type(values, anchors)}"
        return "mapping"
    if kind == "string" and "pattern" in p:
        return "name" if "\\." not in p["pattern"] else "node.attribute"
    return kind or "any"
