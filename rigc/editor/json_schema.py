"""The JSON Schema (draft 2020-12) of the spec *source* format, for editors.

Why: an editor with the YAML language server (VS Code's YAML extension,
Neovim, Helix, JetBrains) completes keys and marks errors as the rigger
types, given `# yaml-language-server: $schema=rigc.schema.json` at the top of
a spec. rigc itself never validates with this schema: pydantic stays the one
authority, and this schema is derived from it so the two cannot drift.

What it describes is what people write, not only the expanded spec:

* the node sections come from the assembled Spec model's own
  `model_json_schema()` (every key, type, default, enum and limit);
* `include`, `components` (params and body), `instances`/`use` (with
  `mirror`) come from the key lists of rigc.spec.components;
* every list item may be a `forEach` loop whose `item`/`items` are items of
  that list;
* every non-object value may instead be a string holding `${...}` (a
  template, typed once substituted), except the `type:` that picks a kind.

Two documents share the same definitions: the top-level spec (header plus
sections) and a part file included by it (sections, components, instances,
includes and a description; no header).

Discriminated unions (`deformers`, `constraints`, `ik`, `poseReaders`) are
written as if/then on `type` rather than pydantic's `oneOf`, so a validator
reports the error inside the kind that was meant, at the key rigc names,
instead of "matches none of six branches". Templates and loops use
if/then/else for the same reason.
"""

from __future__ import annotations

import copy
from typing import Any

DIALECT = "https://json-schema.org/draft/2020-12/schema"
TEMPLATE = {"description": "a string holding ${...}: a template, substituted (and typed) "
                           "before validation", "type": "string", "pattern": r"\$\{"}
_IS_TEMPLATE = {"$ref": "#/$defs/Template"}
_MAPS = ("properties", "patternProperties", "$defs")
_DATA = ("default", "enum", "const", "examples")
_IS_LOOP = {"type": "object", "required": ["forEach"]}

# Descriptions for keys whose model field carries none (shared names across kinds).
GLOSSARY = {
    "name": "the node's name: letters, digits and '_', not starting with a digit",
    "parent": "the parent transform's name (omitted: a root)",
    "translate": "[x, y, z] in spec units",
    "rotate": "[x, y, z] Euler angles in degrees, applied in rotateOrder",
    "scale": "[x, y, z] scale factors",
    "rotateAxis": "[x, y, z] degrees: the rotate axis (Maya's RA), after rotate",
    "rotateOrder": "which axis turns first: xyz rotates about X first (R = Rz·Ry·Rx)",
    "jointOrient": "[x, y, z] degrees: the joint's rest orientation, before rotate",
    "segmentScaleCompensate": "undo the parent's scale (Maya's default: true)",
    "attributes": "custom attributes: animatable and drivable",
    "mesh": "the name of the mesh this deformer or reader works on",
    "envelope": "0 .. 1: how much of the deformer's effect is applied (animatable)",
    "weights": "per-vertex weights",
    "influences": "the transforms (joints, muscles) that deform the mesh",
    "maxInfluences": "the most influences per vertex; weights are normalised to them",
    "method": "the skinning method",
    "driven": "the node (or node.attribute) this item writes",
    "driver": "the node (or node.attribute) this item reads",
    "targets": "what this item blends between or aims at",
    "axes": "the channels claimed, a list such as [x] (the rest keep their own values)",
    "file": "a file next to the spec (relative to its folder, never outside it)",
    "keys": "[[frame, value], ...] or [[frame, value, tangent], ...]",
    "tangents": "the curve's tangents (per key: a third element)",
    "startJoint": "the first joint of the chain",
    "endJoint": "the last joint of the chain (below startJoint)",
    "poleVector": "a node (pole-vector constraint), [x, y, z] world position, or omitted",
    "startFrame": "the frame the simulation starts from (default: the first of `frames`)",
    "substeps": "simulation steps per frame",
}

# Descriptions of the header's keys (a spec's top level only).
HEADER_NOTES = {
    "rigc": "the version of the spec format: 1",
    "name": "the rig's name (output files are named after the spec's file)",
    "description": "free text about the rig",
    "units": "the length unit of every number in the spec: cm or m",
    "fps": "frames per second: frame f is at f / fps seconds",
    "frames": "the rig's frame range 'A:B', both ends included (bakes default to it)",
    "tests": "the rig's golden test: frames and tolerance",
}


def source_schemas(spec_model) -> tuple[dict, dict]:
    """(spec schema, part-file schema) for the assembled Spec model.

    `spec_model`: the pydantic model rigc validates an expanded spec with
    (rigc.compile.spec_model.spec_model()[0]). Both results are plain JSON data.
    """
    from rigc.spec import components as comp
    from rigc.spec.mirror import PLANES

    core = spec_model.model_json_schema(ref_template="#/$defs/{model}")
    defs = {name: _source(d) for name, d in core.pop("$defs", {}).items()}
    defs["Template"] = TEMPLATE
    defs["Loop"] = LOOP
    props = {k: _unwrapped(_source(v)) for k, v in core["properties"].items()}
    _describe(props, HEADER_NOTES)
    for d in defs.values():
        _describe(d.get("properties", {}), GLOSSARY)
    header_keys = [k for k in spec_model.model_fields if k in _header_names()]
    header = {k: props[k] for k in header_keys}
    sections = {k: v for k, v in props.items() if k not in header_keys}

    defs["Include"] = {
        "description": "a file or list of files to read first, relative to the top-level "
                       "spec's folder and inside it",
        "anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}]}
    defs["Instance"] = _instance(tuple(PLANES))
    defs["Instances"] = {"description": "component instances, expanded in order",
                         "type": "array", "items": _loop({"$ref": "#/$defs/Instance"})}
    defs["Component"] = _component(comp.PARAM_TYPES, sections)
    defs["Components"] = {"description": "reusable rig parts: name -> {params, body}",
                          "type": "object",
                          "propertyNames": {"pattern": "^[A-Za-z_][A-Za-z0-9_]*$"},
                          "additionalProperties": {"$ref": "#/$defs/Component"}}
    features = {"include": {"$ref": "#/$defs/Include"},
                "components": {"$ref": "#/$defs/Components"},
                "instances": {"$ref": "#/$defs/Instances"},
                "use": {"$ref": "#/$defs/Instances", "description": "a synonym of instances"}}

    spec = {"$schema": DIALECT,
            "title": "rigc spec (schema version 1)",
            "description": "A rigc rig spec: header, node sections, includes, components, "
                           "instances, forEach loops and ${...} templates.",
            "type": "object", "additionalProperties": False,
            "required": core.get("required", ["rigc", "name"]),
            "properties": {**header, **sections, **features}, "$defs": defs}
    part = {"$schema": DIALECT,
            "title": "rigc part file (included by a spec)",
            "description": "A file a spec includes: sections, components, instances and "
                           "includes, with no header.",
            "type": "object", "additionalProperties": False,
            "properties": {"description": copy.deepcopy(header.get("description", {})),
                           **sections, **features},
            "$defs": copy.deepcopy(defs)}
    return spec, part


def _header_names() -> tuple[str, ...]:
    from rigc.spec.schema import Header

    return tuple(Header.model_fields)


def _describe(props: dict, notes: dict) -> None:
    for key, value in props.items():
        if isinstance(value, dict) and "description" not in value and key in notes:
            value["description"] = notes[key]


def _source(node: Any) -> Any:
    """A pydantic schema node rewritten for the source format (recursively)."""
    if isinstance(node, list):
        return [_source(x) for x in node]
    if not isinstance(node, dict):
        return node
    if "discriminator" in node and "oneOf" in node:
        return _dispatch(node)
    out = {}
    for key, value in node.items():
        if key in _MAPS:  # name -> schema: the names are not keywords
            out[key] = {name: _source(v) for name, v in value.items()}
        elif key in _DATA:
            out[key] = value
        else:
            out[key] = _source(value)
    out.pop("title", None)
    if "patternProperties" in out and len(out["patternProperties"]) == 1:
        (pattern, value), = out.pop("patternProperties").items()  # dict[Identifier|Address, X]
        out["propertyNames"] = _templated({"type": "string", "pattern": pattern})
        out["additionalProperties"] = value
    if out.get("type") == "array" and "items" in out:
        out["items"] = _loop(out["items"])
    if _templatable(out):
        return _templated(out)
    return out


def _unwrapped(node: dict) -> dict:
    """A top-level key's schema without the template branch (a section is never a template)."""
    if node.get("then") is True and "else" in node:
        return {**{k: node[k] for k in ("description", "default") if k in node}, **node["else"]}
    return node


def _templatable(node: dict) -> bool:
    kind = node.get("type")
    return (kind in ("number", "integer", "boolean", "array")
            or (kind == "string" and "pattern" in node)
            or (("enum" in node or "const" in node) and kind != "object"))


def _templated(node: dict) -> dict:
    """`node`, or a string holding ${...}; description and default stay outside."""
    outer = {k: node.pop(k) for k in ("description", "default") if k in node}
    return {**outer, "if": _IS_TEMPLATE, "then": True, "else": node}


def _loop(item: Any) -> dict:
    """A list item, or a forEach loop producing such items (the loop's keys: $defs/Loop)."""
    return {"if": _IS_LOOP,
            "then": {"$ref": "#/$defs/Loop",
                     "properties": {"item": item, "items": {"type": "array", "items": item}}},
            "else": item}


LOOP = {
    "description": "repeat: {forEach: var, range: [first, last] | in: list, item: X | "
                   "items: [X, ...]}, ${var} bound in the body",
    "type": "object", "additionalProperties": False, "required": ["forEach"],
    "properties": {
        "forEach": {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*$",
                    "description": "the loop variable's name"},
        "range": {"description": "[first, last], integers, both ends included",
                  "type": "array", "minItems": 2, "maxItems": 2,
                  "items": {"anyOf": [{"type": "integer"}, _IS_TEMPLATE]}},
        "in": {"description": "the values to loop over: a list, or a ${...} list parameter",
               "anyOf": [{"type": "array"}, _IS_TEMPLATE]},
        "item": {"description": "the item made for each value, of the list's own kind"},
        "items": {"description": "several items per value", "type": "array"}},
    "oneOf": [{"required": ["range"]}, {"required": ["in"]}]}


def _dispatch(node: dict) -> dict:
    """A discriminated union as if/then on its tag (one branch checked, clear errors)."""
    tag = node["discriminator"]["propertyName"]
    mapping = node["discriminator"]["mapping"]
    return {"type": "object", "required": [tag],
            "properties": {tag: {"enum": list(mapping), "description": "which kind"}},
            "allOf": [{"if": {"properties": {tag: {"const": value}}, "required": [tag]},
                       "then": {"$ref": ref}} for value, ref in mapping.items()]}


def _instance(planes) -> dict:
    props = {
        "component": {"type": "string", "description": "the component to instantiate"},
        "name": {"type": "string", "description": "${name} in the body (default: the "
                                                  "component's name)"},
        "prefix": {"type": "string", "description": "${prefix} in the body"},
        "suffix": {"type": "string", "description": "${suffix} in the body"},
        "parent": {"type": "string", "description": "the parent of every body joint without "
                                                    "one; ${parent} in the body"},
        "params": {"type": "object", "description": "the component's parameters by name"},
        "mirror": {"description": "true, or {plane, replace, keepOriginal}: also (or only) "
                                  "the mirror image",
                   "anyOf": [{"type": "boolean"}, {
                       "type": "object", "additionalProperties": False,
                       "properties": {
                           "plane": {"enum": list(planes), "default": "yz"},
                           "replace": {"description": "[from, to] or a list of such pairs "
                                                      "(default [_L, _R])",
                                       "type": "array", "minItems": 1},
                           "keepOriginal": {"type": "boolean", "default": True}}}]},
    }
    return {"description": "an instance of a component", "type": "object",
            "additionalProperties": False, "required": ["component"], "properties": props}


def _component(param_types, sections: dict) -> dict:
    param = {"type": "object", "additionalProperties": False, "required": ["type"],
             "properties": {"type": {"enum": list(param_types)},
                            "default": {"description": "omitted: the parameter is required"},
                            "min": {"type": "number"}, "max": {"type": "number"},
                            "description": {"type": "string"}}}
    body = {"description": "any node sections, and nested instances", "type": "object",
            "additionalProperties": False,
            "properties": {**sections, "instances": {"$ref": "#/$defs/Instances"},
                           "use": {"$ref": "#/$defs/Instances"}}}
    props = {"params": {"type": "object", "additionalProperties": param,
                        "propertyNames": {"pattern": "^[A-Za-z_][A-Za-z0-9_]*$"}},
             "body": body, "description": {"type": "string"}}
    return {"description": "a component: typed params and a body of sections",
            "type": "object", "additionalProperties": False, "required": ["body"],
            "properties": props}
