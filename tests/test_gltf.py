"""glTF export: every shipped spec, evaluated by an independent glTF evaluator
(tests/gltf_reference.py, the glTF spec's rules) and checked by the Khronos
validator (npm gltf-validator, run with Node), reproduces rigc's output."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gltf_reference import Gltf
from helpers import ROOT, rigc, spec
from tools import require_tool
from rigc.api import load
from rigc.io.gltf_export import export_gltf
from rigc.io.rigview import rig_export

SPECS = sorted((ROOT / "specs").glob("*.yaml"))
M_PER_CM = 0.01
TOL_M = 1e-6  # 1e-4 cm: float32 storage of joint TRS, IBMs and positions

_VALIDATE_JS = r"""
const fs = require('fs');
const v = require(process.argv[2]);
(async () => {
  const out = [];
  for (const f of process.argv.slice(3)) {
    const r = await v.validateBytes(new Uint8Array(fs.readFileSync(f)), {maxIssues: 100});
    out.push({file: f, errors: r.issues.numErrors,
              messages: r.issues.messages.filter(m => m.severity === 0)});
  }
  console.log(JSON.stringify(out));
})();
"""


@pytest.fixture(scope="session")
def validate(tmp_path_factory):
    """validate(paths) -> [{file, errors, messages}] from the Khronos glTF validator."""
    module = require_tool("gltf-validator", "check rigc's glTF files against the glTF spec")
    node = shutil.which("node")
    script = tmp_path_factory.mktemp("validator") / "validate.js"
    script.write_text(_VALIDATE_JS)

    def run(paths) -> list[dict]:
        proc = subprocess.run([node, str(script), str(module), *map(str, paths)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout)

    return run


def _check_reproduces(program, path: Path, frames, tol=TOL_M) -> float:
    """Max distance (m) between the glTF's own skinning and rigc's output at `frames`."""
    g = Gltf(path)
    result = program.evaluate(frames)
    scale = M_PER_CM if program.units == "cm" else 1.0
    worst = 0.0
    mesh_nodes = [i for i, n in enumerate(g.doc.nodes) if n.mesh is not None]
    assert len(mesh_nodes) == len(program.meshes)
    for node in mesh_nodes:
        name = g.doc.nodes[node].name
        for k, f in enumerate(frames):
            if g.doc.nodes[node].skin is not None:
                got = g.skinned_points(node, f / program.fps, 0)[0]
            else:  # unskinned: mesh positions plus morph targets
                got = _unskinned(g, node, f / program.fps)
            worst = max(worst, float(np.abs(got - result.meshes[name][k] * scale).max()))
    assert worst < tol, worst
    return worst


def _unskinned(g: Gltf, node: int, t: float) -> np.ndarray:
    mats, weights = g.locals_at(t, 0)
    prim = g.doc.meshes[g.doc.nodes[node].mesh].primitives[0]
    p = g.accessor(prim.attributes.POSITION)
    for k, target in enumerate(prim.targets or []):
        p = p + weights.get(node, [0] * (k + 1))[k] * g.accessor(target["POSITION"])
    return p


@pytest.fixture(scope="module")
def shipped(tmp_path_factory, validate):
    """Every shipped spec exported (deformers baked) and validated in one validator run."""
    folder = tmp_path_factory.mktemp("shipped")
    out = {}
    for path in SPECS:
        try:
            program = load(path)
            a, b = program.frame_range
            frames = np.arange(a, b + 1.0)
            target = folder / f"{path.stem}.glb"
            export_gltf(rig_export(program, frames, bake_deformers=True), target)
            out[path.stem] = (program, frames, target)
        except Exception as exc:  # reported by that spec's own test
            out[path.stem] = exc
    done = [v[2] for v in out.values() if isinstance(v, tuple)]
    reports = {Path(r["file"]).stem: r for r in validate(done)} if done else {}
    return {k: v + (reports[k],) if isinstance(v, tuple) else v for k, v in out.items()}


@pytest.mark.parametrize("stem", [p.stem for p in SPECS])
def test_shipped_spec_exports_valid_gltf_reproducing_rigc(stem, shipped):
    if isinstance(shipped[stem], Exception):
        raise shipped[stem]
    program, frames, out, report = shipped[stem]
    assert report["errors"] == 0, report["messages"]
    check = np.unique(np.concatenate([frames[::7], frames[-1:]]))
    _check_reproduces(program, out, check)


def test_gltf_json_embeds_its_buffer_and_validates(tmp_path, validate):
    program = load(ROOT / "specs" / "walk_cycle.yaml")
    frames = np.arange(1.0, 26.0)
    out = tmp_path / "walk.gltf"
    export_gltf(rig_export(program, frames), out)
    doc = json.loads(out.read_text())
    assert doc["buffers"][0]["uri"].startswith("data:application/octet-stream;base64,")
    assert doc["asset"]["version"] == "2.0"
    # frame f is at f / fps seconds
    times = Gltf(out).accessor(doc["animations"][0]["samplers"][0]["input"])[:, 0]
    np.testing.assert_allclose(times, frames / 24.0, rtol=1e-7)
    _check_reproduces(program, out, frames[::4])
    assert validate([out])[0]["errors"] == 0


SIX = """
fps: 24
frames: "0:12"
joints:
  - {name: j0, translate: [0, 0, 0]}
  - {name: j1, parent: j0, translate: [2, 0, 0]}
  - {name: j2, parent: j1, translate: [2, 0, 0]}
  - {name: j3, parent: j2, translate: [2, 0, 0]}
  - {name: j4, parent: j3, translate: [2, 0, 0]}
  - {name: j5, parent: j4, translate: [2, 0, 0]}
meshes:
  - {name: m, tube: {along: [j0, j1, j2, j3, j4, j5], radius: 0.5, ringsPerSegment: 2, sides: 6}}
deformers:
  - {type: skinCluster, mesh: m, influences: [j0, j1, j2, j3, j4, j5],
     weights: {auto: true, power: 1}, maxInfluences: 6%s}
animation:
  j1.rotateZ: {keys: [[0, 0], [12, 50]]}
  j3.rotateX: {keys: [[0, 0], [12, 350]], tangents: linear}
  j4.rotateY: {keys: [[0, 0], [12, -70]]}
"""


def test_six_influences_use_two_joint_sets_and_quaternions_stay_continuous(tmp_path, validate):
    program = spec(tmp_path, SIX % "")
    frames = np.arange(0.0, 13.0)
    out = tmp_path / "six.glb"
    export_gltf(rig_export(program, frames), out)
    g = Gltf(out)
    attrs = g.doc.meshes[0].primitives[0].attributes
    assert attrs.JOINTS_1 is not None and attrs.WEIGHTS_1 is not None
    w = np.concatenate([g.accessor(attrs.WEIGHTS_0), g.accessor(attrs.WEIGHTS_1)], axis=1)
    assert (np.count_nonzero(w, axis=1) > 4).any()
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-6)
    # j3 turns 350 degrees about X: every key stays in the previous key's hemisphere
    j3 = next(i for i, n in enumerate(g.doc.nodes) if n.name == "j3")
    anim = g.doc.animations[0]
    (ch,) = [c for c in anim.channels if c.target.node == j3 and c.target.path == "rotation"]
    q = g.accessor(anim.samplers[ch.sampler].output)
    assert (np.sum(q[1:] * q[:-1], axis=1) > 0).all()
    assert q[-1, 3] < 0  # 350 degrees continued, not wrapped to -10
    _check_reproduces(program, out, frames, tol=1e-6 * 1)
    assert validate([out])[0]["errors"] == 0


def test_dual_quaternion_skin_is_reported_lossy_or_baked_into_morph_targets(tmp_path, validate):
    program = spec(tmp_path, SIX % ", method: dualQuaternion")
    frames = np.arange(0.0, 13.0)
    plain = rig_export(program, frames)
    assert len(plain.lossy) == 1 and "dualQuaternion" in plain.lossy[0]
    assert "left out" in plain.lossy[0]
    baked = rig_export(program, frames, bake_deformers=True)
    assert "baked into 13 morph targets" in baked.lossy[0]
    out = tmp_path / "dq.glb"
    export_gltf(baked, out)
    assert len(Gltf(out).doc.meshes[0].primitives[0].targets) == 13
    _check_reproduces(program, out, frames[::3])
    assert validate([out])[0]["errors"] == 0


def test_export_cli_picks_format_and_prints_the_lossy_report(tmp_path):
    from click.testing import CliRunner

    from rigc.cli import main

    (tmp_path / "dq.yaml").write_text("rigc: 1\nname: t\n" + SIX % ", method: dualQuaternion")
    proc = rigc("export", tmp_path / "dq.yaml", "-o", tmp_path / "dq.glb")
    assert proc.returncode == 0, proc.stderr
    assert "lossy export" in proc.stderr and "dualQuaternion" in proc.stderr
    assert (tmp_path / "dq.glb").read_bytes()[:4] == b"glTF"
    runner = CliRunner()
    res = runner.invoke(main, ["export", str(tmp_path / "dq.yaml"), "-o",
                               str(tmp_path / "dq.gltf"), "--frames", "-2:3"])
    assert res.exit_code == 2 and "negative" in res.output
    res = runner.invoke(main, ["export", str(tmp_path / "dq.yaml"), "-o", str(tmp_path / "x.xyz")])
    assert res.exit_code == 2 and "--format" in res.output
    assert not (tmp_path / "dq.gltf").exists()
