"""Make the shape files the shipped specs reference (deterministic; rerun to regenerate).

    python specs/make_shapes.py

* elbow_corrective_sculpt.obj: the arm of elbow_corrective.yaml as skinned
  at its sculpt pose (elbowBend 90) without the corrective, then "sculpted":
  the bicep bulges along the posed normals and the inner elbow is pushed
  back out where linear skinning collapses it.
* human_to_beast_beast.obj: the arm of human_to_beast.yaml as the beast, in
  the human mesh's vertex order: the same tube, along the beast skeleton's
  rest joints, thicker, with a ridge of spines along its top.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import yaml

from rigc.api import load
from rigc.kernels.procedural import tube
from rigc.kernels.rotation import euler_to_matrix

HERE = Path(__file__).resolve().parent


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """OBJ text at full float64 precision (the corrective is exact to the sculpt as read)."""
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path.relative_to(HERE.parent)}")


def _bump(x: np.ndarray, start: float, end: float) -> np.ndarray:
    """sin² bump: 0 outside [start, end], 1 in the middle."""
    s = np.clip((x - start) / (end - start), 0.0, 1.0)
    return np.sin(np.pi * s) ** 2


def elbow_sculpt() -> None:
    spec = yaml.safe_load((HERE / "elbow_corrective.yaml").read_text())
    spec["deformers"] = [d for d in spec["deformers"] if d["type"] != "corrective"]
    spec.pop("drivenKeys")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "elbow_uncorrected.yaml"
        path.write_text(yaml.safe_dump(spec))
        program = load(path)
    posed = program.evaluate([1], {"arm_ctrl.elbowBend": 90}).meshes["arm_skin"][0]
    mesh = program.meshes[0]
    joints = np.array([[0, 140, 0], [30, 140, 0], [56, 140, 0], [64, 140, 0]], dtype=float)
    rest = tube(joints, [5, 4, 3, 2.5], 8, 16)
    radial = rest.vertices - np.c_[rest.param, np.full(len(rest.param), 140.0), np.zeros(len(rest.param))]
    side = np.clip(radial[:, 2] / np.linalg.norm(radial, axis=1), 0.0, 1.0)  # +Z: the flexion side
    normals = _vertex_normals(posed, mesh.faces)
    amount = 1.4 * _bump(rest.param, 8.0, 28.0) * side ** 1.5 + 0.8 * _bump(rest.param, 25.0, 36.0) * side
    write_obj(HERE / "elbow_corrective_sculpt.obj", posed + amount[:, None] * normals, mesh.faces)


def _vertex_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (outward for rigc's tubes)."""
    n = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    out = np.zeros_like(points)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def beast_mesh() -> None:
    shoulder = np.array([0.0, 150.0, 0.0])
    elbow = shoulder + [38.0, 0.0, 0.0]
    wrist = elbow + [34.0, 0.0, 0.0]
    hand = wrist + euler_to_matrix(np.radians([0.0, 0.0, -20.0])) @ [13.0, 0.0, 0.0]
    path = np.array([shoulder, elbow, wrist, hand])
    beast = tube(path, [7.5, 6.0, 4.5, 3.5], 8, 16)  # the human's tube topology: same order
    steps = np.arange(8)[:, None] / 8
    centres = np.vstack([path[i] + steps * (path[i + 1] - path[i]) for i in range(3)] + [path[3:]])
    radial = beast.vertices - np.repeat(centres, 16, axis=0)
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    phi = 2 * np.pi * np.tile(np.arange(16) / 16, len(centres))  # 0 on the tube's top side
    spines = 2.0 * np.cos(phi / 2) ** 16 * (0.5 + 0.5 * np.cos(beast.ring * np.pi / 2))
    write_obj(HERE / "human_to_beast_beast.obj", beast.vertices + spines[:, None] * radial,
              beast.faces)


if __name__ == "__main__":
    elbow_sculpt()
    beast_mesh()
