"""A compiled program as text, in the spirit of a jaxpr (`rigc build SPEC --print`).

A header describes the rig (each skeleton node with its parent, kind and rest
channels; each mesh with its deformer stack), then one line per op, in
evaluation order:

    op3 transform[rotate_order=xyz, has_parent=True] (shoulder.worldMatrix, elbow.translateX,
        ...) -> (elbow.worldMatrix)  # joint elbow @ specs/arm_fk.yaml:14:5

An op's parameters are its saved fields other than slots and origin: plain
values as they are, arrays as dtype[shape] (f64[228,4]), lists as list[N].
The text is for people and for tests and error reports; it is not parsed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

_SLOTS = {"label", "inputs", "outputs", "origin"}
_DTYPES = {"float64": "f64", "float32": "f32", "int64": "i64", "int32": "i32", "bool": "bool"}


def _value(v) -> str:
    if isinstance(v, np.ndarray):
        return f"{_DTYPES.get(v.dtype.name, v.dtype.name)}[{','.join(map(str, v.shape))}]"
    if isinstance(v, (list, tuple)):
        return f"list[{len(v)}]"
    if isinstance(v, dict):
        return f"dict[{len(v)}]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def op_line(i: int, op) -> str:
    """One op: index, kind, parameters, input and output slots, label and origin."""
    params = ", ".join(f"{f.name}={_value(getattr(op, f.name))}" for f in dataclasses.fields(op)
                       if f.name not in _SLOTS and getattr(op, f.name) is not None)
    file, line, col = op.origin
    return (f"op{i} {op.OPCODE}[{params}] ({', '.join(op.inputs)}) -> ({', '.join(op.outputs)})"
            f"  # {op.label} @ {file}:{line}:{col}")


def skeleton_lines(skeleton) -> list[str]:
    lines = [f"skeleton: {len(skeleton)} nodes (depth-first, parents first)"]
    for i, name in enumerate(skeleton.names):
        parent = skeleton.parent_name(i) or "-"
        if skeleton.computed[i]:
            rest = "world matrix computed by its own op"
        else:
            rest = (f"t={_vec(skeleton.translate[i])} r={_vec(skeleton.rotate[i])} "
                    f"ro={skeleton.rotate_orders[i]} s={_vec(skeleton.scale[i])}")
            if skeleton.joint_orient[i].any():
                rest += f" jo={_vec(skeleton.joint_orient[i])}"
            if skeleton.rotate_axis[i].any():
                rest += f" ra={_vec(skeleton.rotate_axis[i])}"
            if skeleton.segment_scale_compensate[i]:
                rest += " ssc"
        custom = [a for a in skeleton.attributes(i) if a.kind != "float" or a.minimum is not None
                  or a.maximum is not None or not _channel(a.name)]
        extra = "".join(f" {a.name}:{a.kind}={a.default:g}"
                        + (f"[{_limit(a.minimum)}..{_limit(a.maximum)}]"
                           if a.minimum is not None or a.maximum is not None else "")
                        for a in custom)
        lines.append(f"  {i} {name} ({skeleton.kinds[i]}) parent={parent} {rest}{extra}")
    return lines


def _channel(name: str) -> bool:
    return name.rstrip("XYZ") in ("translate", "rotate", "scale", "rotateAxis", "jointOrient")


def _limit(x) -> str:
    return "" if x is None else f"{x:g}"


def program_text(program) -> str:
    """The whole program: rig header, then one line per op."""
    a, b = program.frame_range
    lines = [f"program {program.name}: units {program.units}, {program.fps:g} fps, "
             f"frames {a:g}:{b:g}, {len(program.ops)} ops"]
    lines += skeleton_lines(program.rig.skeleton)
    sizes = {m.name: m.vertex_count for m in program.meshes}
    for m in program.rig.meshes:
        stack = "; ".join(f"{d.kind} {d.name} (op{d.op}, {d.export}"
                          + (f", envelope {d.envelope})" if d.envelope else ")")
                          for d in m.deformers) or "none"
        lines.append(f"mesh {m.name}: {sizes[m.name]} vertices, source op{m.source}; "
                     f"deformers: {stack}")
    lines.append("ops:")
    lines += [f"  {op_line(i, op)}" for i, op in enumerate(program.ops)]
    return "\n".join(lines) + "\n"
