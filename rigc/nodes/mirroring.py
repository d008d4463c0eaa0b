"""The driver of the node kinds' mirror hooks (NodeKind.mirror) for mirrored instances.

rigc.spec.mirror renames a mirrored instance's copy and mirrors the transform
sections; it cannot import the kinds (the spec layer sits below them), so the
expansion is handed `kind_mirror()`, which mirrors the sections whose kinds have
hooks: each renamed item is validated into its kind's model (an item that does not
validate is left as it is: the compile's validation reports it, located), the hook
returns the mirrored model, and the values that changed are written back into the
copy's Nodes (rigc.spec.mirror.write_back), so marks survive for later errors.
"""

from __future__ import annotations

from pydantic import TypeAdapter, ValidationError

from rigc.errors import SpecError
from rigc.nodes.registry import load
from rigc.spec.marked import Node, plain
from rigc.spec.mirror import InstanceMirror, MirrorItem, write_back


def kind_mirror():
    """The section hook for rigc.spec.components.expand_document(mirror_items=...)."""
    kinds, sections = load()
    by_section: dict[str, dict] = {}
    for k in kinds:
        by_section.setdefault(k.section, {})[k.type] = k
    whole = {s.name: s for s in sections if s.mirror is not None}

    def mirror_section(section: str, copy: Node, original: Node | None,
                       mirror: InstanceMirror) -> bool:
        if section in whole:
            _mirror_whole(whole[section], copy, original, mirror)
            return True
        table = by_section.get(section)
        if table is None:
            return False
        if not copy.is_list or original is None or not original.is_list:
            return True  # not a list: the compile's validation words it
        for new, old in zip(copy.value, original.value):
            if new.is_dict and old.is_dict:
                _mirror_item(section, table, new, old, mirror)
        return True

    return mirror_section


def _mirror_whole(section, node: Node, original: Node | None, mirror: InstanceMirror) -> None:
    """A section of its own shape (animation:, expressions:) through its Section.mirror."""
    adapter = TypeAdapter(section.annotation)
    try:
        copy = adapter.validate_python(plain(node))
        source = adapter.validate_python(plain(original)) if original is not None else copy
    except ValidationError:
        return  # the compile's validation words it, located
    mirrored = section.mirror(MirrorItem(copy, source, mirror, node))
    write_back(node, adapter.dump_python(mirrored, exclude_unset=True, by_alias=True),
               adapter.dump_python(copy, exclude_unset=True, by_alias=True))


def _mirror_item(section: str, table: dict, node: Node, original: Node,
                 mirror: InstanceMirror) -> None:
    given = node.value.get("type")
    if None in table:  # a single-kind section (meshes)
        kind = table[None]
    else:
        kind = table.get(given.value) if given is not None and isinstance(given.value, str) \
            else None
    if kind is None:
        return  # an unknown type: the compile's validation lists the known ones
    if kind.mirror is None:
        what = f"'{kind.type}' {section}" if kind.type else f"'{section}'"
        raise SpecError(f"mirroring is not defined for {what} yet (mirror the instance "
                        "without it, or instantiate each side)", node.mark)
    try:
        copy = kind.model.model_validate(plain(node))
        source = kind.model.model_validate(plain(original))
    except ValidationError:
        return
    mirrored = kind.mirror(MirrorItem(copy, source, mirror, node))
    write_back(node, mirrored.model_dump(exclude_unset=True, by_alias=True),
               copy.model_dump(exclude_unset=True, by_alias=True))
