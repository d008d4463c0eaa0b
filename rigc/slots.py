"""Slots: the names of the values a compiled program computes, as one typed record.

A slot is (node, attribute, stage):

* ("elbow", "rotateX", None)     "elbow.rotateX"       an attribute's value, (F|1,)
* ("elbow", "rotateX", "base")   "elbow.rotateX@base"  its base value (static or animated)
                                                       where a blending driver (constraint,
                                                       IK) writes the attribute itself
* ("elbow", "worldMatrix", None) "elbow.worldMatrix"   a transform's world matrix, (F|1, 4, 4)
* ("arm", "points", k)           "arm.points@k"        a mesh's points after its first k
                                                       deformers (k = 0: its input), (F|1, V, 3)

Ops, the evaluation environment and the saved program key values by the text form (dict
lookups stay string lookups; the artefact stays JSON). This module is the one place that
writes the text form (Slot.key and the constructors below) and reads it (Slot.parse,
mesh_stage, is_world, unstaged): node and attribute names are identifiers, so the grammar is
unambiguous.
"""

from __future__ import annotations

from dataclasses import dataclass

BASE = "base"  # the stage of a base value under a blending driver
WORLD = "worldMatrix"  # a transform's world-matrix attribute
POINTS = "points"  # a mesh's points attribute (staged by deformer)


@dataclass(frozen=True, slots=True)
class Slot:
    """node: a node or mesh name; attribute: a long attribute name, WORLD or POINTS;
    stage: None, BASE, or a mesh's deformer count (int)."""

    node: str
    attribute: str
    stage: int | str | None = None

    def key(self) -> str:
        """The text form the program uses (the saved artefact's encoding of a slot)."""
        text = f"{self.node}.{self.attribute}"
        return text if self.stage is None else f"{text}@{self.stage}"

    @classmethod
    def parse(cls, key: str) -> "Slot":
        """The record of a text slot; ValueError if `key` is not 'node.attribute[@stage]'."""
        head, at, stage = key.partition("@")
        node, dot, attribute = head.partition(".")
        if not (dot and node and attribute) or "." in attribute or "@" in stage \
                or (at and not stage):
            raise ValueError(f"'{key}' is not a slot 'node.attribute[@stage]'")
        if not at:
            return cls(node, attribute)
        return cls(node, attribute, int(stage) if stage.isdigit() else stage)


def attribute(node: str, attr: str) -> str:
    """'node.attr': an attribute's value."""
    return f"{node}.{attr}"


def world(node: str) -> str:
    """'node.worldMatrix': a transform's world matrix."""
    return f"{node}.{WORLD}"


def base(key: str) -> str:
    """'node.attr@base': the base value of the attribute `key` names."""
    return f"{key}@{BASE}"


def points(mesh: str, stage: int) -> str:
    """'mesh.points@k': a mesh's points after its first `stage` deformers."""
    return f"{mesh}.{POINTS}@{stage}"


def mesh_stage(key: str) -> tuple[str, int] | None:
    """(mesh, k) of a mesh-points slot; None for every other slot (cheap: called per op
    input when a program splits into its rig and mesh parts)."""
    mesh, sep, stage = key.partition(f".{POINTS}@")
    return (mesh, int(stage)) if sep and stage.isdigit() else None


def is_world(key: str) -> bool:
    """Whether `key` is a transform's world-matrix slot."""
    return key.endswith(f".{WORLD}")


def unstaged(key: str) -> str:
    """'node.attr' of 'node.attr@stage' (the attribute a staged slot belongs to)."""
    return key.partition("@")[0]
