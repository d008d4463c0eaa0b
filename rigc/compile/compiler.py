"""Spec file -> Program: load, validate, declare, drive, lower, schedule."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from rigc.compile.builder import Builder
from rigc.compile.hierarchy import emit_transform_ops, resolve_hierarchy
from rigc.compile.fuse import fuse
from rigc.compile.rig_description import describe
from rigc.compile.schedule import schedule
from rigc.compile.spec_model import spec_model, validate
from rigc.errors import Mark, SpecError
from rigc.evaluate.program import (PROGRAM_SUFFIX, AttributeInfo, MeshOutput, Program,
                                   spec_hash_of)
from rigc.kernels.curve import curve_to_arrays
from rigc.nodes.animation import (check_rotation_writers, rotation_curve_slots,
                                  rotation_curves_op)
from rigc.nodes.joint_orient import place_and_orient
from rigc.nodes.mirroring import kind_mirror
from rigc.ops.sources import AttributeSourcesOp
from rigc.spec.components import expand_document
from rigc.spec.loader import collector_paused, load_yaml_file
from rigc.bounds import parse_frame_range
from rigc import slots


def compile_file(path: str | Path, extra_animation=None, draft_sculpts: bool = False) -> Program:
    """Compile a spec; every problem with it is a SpecError.

    `extra_animation`: an AnimationLayer (`--anim`) whose curves replace the
    spec's own on the attributes they name (applied after the drive phase).
    `draft_sculpts`: a corrective sculpt file that does not exist yet gives its target
    zero deltas and a located warning (`rigc pose --at-pose`), not an error.

    numpy's floating-point warnings are silenced (they would reach the user's
    terminal before the error): what matters is checked explicitly instead,
    e.g. every rest-pose matrix must be finite.
    """
    with np.errstate(all="ignore"), collector_paused():
        return _compile(Path(path), extra_animation, draft_sculpts)


def program_from_path(path: str | Path) -> Program:
    """A compiled program (.rigc: loaded) or a spec (.yaml/.yml: compiled) by its path:
    what rigc.api.load does without its animation layers and caches, for the layers
    below the API (a farm worker loading the job's rig)."""
    path = Path(path)
    if path.suffix == PROGRAM_SUFFIX:
        _check_program_file(path)
        return Program.load(path)  # imports only the op modules its records name
    if path.suffix not in (".yaml", ".yml"):
        raise SpecError(f"'{path}' is neither a spec (.yaml) nor a compiled program (.rigc)",
                        Mark(str(path)))
    return compile_file(path)


def _check_program_file(path: Path) -> None:
    """A compiled program must be a regular file: np.load would block on a FIFO."""
    from rigc.regular_files import check_regular

    try:
        check_regular(path)
    except FileNotFoundError:
        return  # Program.load words it
    except OSError as exc:
        raise SpecError(f"cannot read '{path}': {exc.strerror or exc}", Mark(str(path))) from None


def _compile(path: Path, extra_animation=None, draft_sculpts: bool = False) -> Program:
    doc = expand_document(load_yaml_file(path), path, mirror_items=kind_mirror())
    spec = validate(doc)
    _, kinds, sections = spec_model()
    b = Builder(spec, doc, path.parent, draft_sculpts=draft_sculpts)
    b.files.append(path.resolve())
    b.files += getattr(doc, "includes", [])  # included spec files count for the spec hash

    by_section: dict[str, dict] = {}
    for k in kinds:
        by_section.setdefault(k.section, {})[k.type] = k

    def run(phase: str, *extra) -> None:
        """One phase over every section's items, in registry then spec order."""
        for section, table in by_section.items():
            step = {t: getattr(k, phase) for t, k in table.items()}
            if all(fn is None for fn in step.values()):
                continue  # e.g. 10,000 joints have nothing to lower
            only = next(iter(step.values())) if len(step) == 1 else None
            for item in getattr(spec, section):
                fn = only if only is not None else step[getattr(item, "type", None)]
                if fn is not None:
                    fn(item, b, *extra)
        for s in sections:
            if getattr(s, phase) is not None:
                getattr(s, phase)(getattr(spec, s.name), b, *extra)

    run("declare")
    order = resolve_hierarchy(b)
    place_and_orient(b, order)  # joints' position: and orient: (rigc.nodes.joint_orient)
    run("drive")
    if extra_animation is not None:
        from rigc.nodes.animation import apply_layer

        apply_layer(extra_animation, b)
    _check_rest_pose(b)
    _check_replaced_animation(b)
    check_rotation_writers(b)
    b.emit(_sources_op(b, rotation_curve_slots(b)))
    rotations = rotation_curves_op(b)
    if rotations is not None:
        b.emit(rotations)
    emit_transform_ops(b, order)
    run("lower")
    program = _program(spec, b, fuse(schedule(b.ops)), path)
    run("finalize", program)
    if b.warnings:
        program.summary["warnings"] = list(b.warnings)
    return program


def _check_rest_pose(b: Builder) -> None:
    for name, matrix in b.rest_world.items():
        if not np.isfinite(matrix).all():
            raise SpecError(f"the rest pose of '{name}' is not finite (a zero scale above it under "
                            "segmentScaleCompensate, or values too large)", b.nodes[name].mark)


def _check_replaced_animation(b: Builder) -> None:
    for slot, (curve, mark) in b.animated.items():
        d = b.drivers.get(slot)
        if d is not None and not d.blends:
            raise SpecError(f"'{slot}' is animated (line {mark.line}) and also driven by "
                            f"{d.label}; an expression or driven key replaces the attribute's "
                            "value, so remove one of them", d.mark)


def _sources_op(b: Builder, elsewhere: set[str]) -> AttributeSourcesOp:
    """Every attribute's base value but those of `elsewhere` (quaternion-curve channels)."""
    const_slots, const_values, curve_slots, curves = [], [], [], []
    drivers, animated = b.drivers, b.animated
    for node in b.nodes.values():
        for attr, adef in node.attrs.items():
            slot = slots.attribute(node.name, attr)
            d = drivers.get(slot)
            if (d is not None and not d.blends) or slot in elsewhere:
                continue
            out = slot if d is None else b.base(slot)
            if slot in animated:
                curve_slots.append(out)
                curves.append(curve_to_arrays(animated[slot][0]))
            else:
                const_slots.append(out)
                const_values.append(adef.default)
    return AttributeSourcesOp(label="attribute values", inputs=(),
                              outputs=tuple(const_slots + curve_slots),
                              origin=(b.doc.file, 1, 1),
                              const_values=np.array(const_values, dtype=np.float64),
                              curves=curves)


def _program(spec, b: Builder, ops, path: Path) -> Program:
    meshes = []
    for name, rec in b.meshes.items():
        meshes.append(MeshOutput(name=name, slot=b.points_slot(name),
                                 faces=np.asarray(rec.faces, dtype=np.int64), uvs=rec.uvs,
                                 vertex_count=len(rec.rest)))
    attributes = {}
    aliases = {}
    drivers = b.drivers
    for node in b.nodes.values():
        aliases.update(node.aliases)
        for attr in node.attrs:
            slot = slots.attribute(node.name, attr)
            d = drivers.get(slot)
            low, high = node.attrs[attr].minimum, node.attrs[attr].maximum
            if d is None:  # an undriven attribute is its own base slot
                attributes[slot] = AttributeInfo(slot, None, low, high)
            else:
                attributes[slot] = AttributeInfo(b.base(slot) if d.blends else None, d.label,
                                                 low, high)
    kinds = Counter(n.kind for n in b.nodes.values())
    summary = {
        "nodes": len(b.nodes),
        "kinds": dict(sorted(kinds.items())),
        "joints": kinds.get("joint", 0),
        "meshes": len(meshes),
        "vertices": sum(m.vertex_count for m in meshes),
        "deformers": sum(r.deformers for r in b.meshes.values()),
        "ops": len(ops),
    }
    golden = spec.tests.golden
    tests = {"golden": {"frames": golden.frames, "atol": golden.atol}} if golden else {}
    return Program(
        name=spec.name, units=spec.units, fps=spec.fps,
        frame_range=parse_frame_range(spec.frames), spec_file=str(path),
        spec_hash=spec_hash_of(b.files), ops=ops, meshes=meshes,
        transforms={n.name: b.world(n.name) for n in b.nodes.values() if n.is_transform},
        attributes=attributes, aliases=aliases, tests=tests, summary=summary,
        sources=[str(f) for f in b.files], rig=describe(b, ops),
    )
