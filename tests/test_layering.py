"""rigc's layers: every import points down, there are no import cycles, and every module
has a layer (a new module must be placed in LAYER_OF; there is no list of exceptions).

The import graph is read with `ast` from the source, so imports inside functions (the
lazy imports that keep `rigc pose` fast) count exactly like those at the top. Importing
`rigc.a.b` also runs the packages `rigc` and `rigc.a`, so those are edges too (except a
module's own enclosing packages, which Python always initialises first).

The same table is on the architecture page of the documentation (docs/internals/
architecture.md); change both together.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "rigc"

# bottom up; a module may import its own layer and the layers below it
LAYERS = (
    "foundation",  # errors, slots, bounds, safe file access, cache paths, data files
    "kernels",  # pure array functions; the expression language
    "spec",  # YAML loading, the header and shared spec models, components, mirroring
    "ops",  # the program's instructions (Op, simulation ops, one module per kind)
    "program",  # the compiled Program: evaluation, the saved artefact
    "lowering",  # what node kinds lower into: the Builder, the transform hierarchy
    "kinds",  # node kinds: spec model + declare/drive/lower, and their registry
    "compile",  # the root Spec model from the registry; spec file -> Program
    "run",  # bakes, the farm, the program cache
    "io",  # exports, imports, pictures, goldens, editor schemas
    "api",  # the Python API
    "commands",  # CLI command groups and their error guard
    "cli",  # the `rigc` command
)

LAYER_OF = {
    # foundation
    "rigc": "foundation",
    "rigc.errors": "foundation",
    "rigc.cache_paths": "foundation",
    "rigc.slots": "foundation",
    "rigc.bounds": "foundation",
    "rigc.regular_files": "foundation",
    "rigc.cache_prune": "foundation",
    "rigc.io.clobber": "foundation",
    "rigc.io": "foundation",
    "rigc.io.atomic": "foundation",
    "rigc.io.crc_combine": "foundation",
    "rigc.io.meshio": "foundation",
    "rigc.io.npzdata": "foundation",
    "rigc.io.curve_file": "foundation",
    "rigc.io.deformer_weights": "foundation",
    # kernels
    "rigc.kernels": "kernels",
    "rigc.kernels.blendshape": "kernels",
    "rigc.kernels.blendshape_fast": "kernels",
    "rigc.kernels.bspline": "kernels",
    "rigc.kernels.channels": "kernels",
    "rigc.kernels.constraint": "kernels",
    "rigc.kernels.csr": "kernels",
    "rigc.kernels.curve": "kernels",
    "rigc.kernels.quat_curve": "kernels",
    "rigc.kernels.curve_bank": "kernels",
    "rigc.kernels.flesh": "kernels",
    "rigc.kernels.flesh_jit": "kernels",
    "rigc.kernels.ik": "kernels",
    "rigc.kernels.loft": "kernels",
    "rigc.kernels.procedural": "kernels",
    "rigc.kernels.rotation": "kernels",
    "rigc.kernels.skin": "kernels",
    "rigc.kernels.skin_dq": "kernels",
    "rigc.kernels.skin_csr32": "kernels",
    "rigc.kernels.skin_threads": "kernels",
    "rigc.kernels.skin_dq_fast": "kernels",
    "rigc.kernels.skin_fast": "kernels",
    "rigc.kernels.numba_start": "kernels",
    "rigc.kernels.strands": "kernels",
    "rigc.kernels.symmetry": "kernels",
    "rigc.kernels.strands_fast": "kernels",
    "rigc.kernels.strands_jit": "kernels",
    "rigc.kernels.strand_tube": "kernels",
    "rigc.kernels.weights": "kernels",
    "rigc.kernels.xform": "kernels",
    "rigc.kernels.xform_jit": "kernels",
    "rigc.kernels.ik_jit": "kernels",
    "rigc.kernels.curve_jit": "kernels",
    "rigc.expr": "kernels",
    "rigc.expr.build": "kernels",
    "rigc.expr.compiler": "kernels",
    "rigc.expr.evaluate": "kernels",
    "rigc.expr.functions": "kernels",
    "rigc.expr.lexer": "kernels",
    "rigc.expr.limits": "kernels",
    "rigc.expr.parser": "kernels",
    "rigc.expr.statement": "kernels",
    # spec
    "rigc.spec": "spec",
    "rigc.spec.base": "spec",
    "rigc.spec.components": "spec",
    "rigc.spec.loader": "spec",
    "rigc.spec.flow_depth": "spec",
    "rigc.spec.marked": "spec",
    "rigc.spec.mirror": "spec",
    "rigc.spec.schema": "spec",
    "rigc.spec.suggest": "spec",
    "rigc.spec.template": "spec",
    # ops
    "rigc.evaluate": "ops",
    "rigc.evaluate.ops": "ops",
    "rigc.evaluate.op_kinds": "ops",
    "rigc.evaluate.simulation": "ops",
    "rigc.ops": "ops",
    "rigc.ops.beast": "ops",
    "rigc.ops.blend_shape": "ops",
    "rigc.ops.constraints": "ops",
    "rigc.ops.driven_keys": "ops",
    "rigc.ops.expressions": "ops",
    "rigc.ops.ik": "ops",
    "rigc.ops.ik_chain": "ops",
    "rigc.ops.ik_spline": "ops",
    "rigc.ops.space_switch": "ops",
    "rigc.ops.jiggle": "ops",
    "rigc.ops.dynamic_curves": "ops",
    "rigc.ops.meshes": "ops",
    "rigc.ops.muscle": "ops",
    "rigc.ops.pose_readers": "ops",
    "rigc.ops.skin_cluster": "ops",
    "rigc.ops.sliding": "ops",
    "rigc.ops.sources": "ops",
    "rigc.ops.quaternion_curves": "ops",
    "rigc.ops.transforms": "ops",
    "rigc.ops.twist": "ops",
    # program
    "rigc.evaluate.program": "program",
    "rigc.evaluate.artefact": "program",
    "rigc.evaluate.printer": "program",
    "rigc.evaluate.rig": "program",
    # lowering
    "rigc.compile": "lowering",
    "rigc.compile.builder": "lowering",
    "rigc.compile.hierarchy": "lowering",
    # kinds
    "rigc.nodes": "kinds",
    "rigc.nodes.registry": "kinds",
    "rigc.nodes.animation": "kinds",
    "rigc.nodes.beast": "kinds",
    "rigc.nodes.blend_shape": "kinds",
    "rigc.nodes.constraints": "kinds",
    "rigc.nodes.corrective": "kinds",
    "rigc.nodes.driven_keys": "kinds",
    "rigc.nodes.expressions": "kinds",
    "rigc.nodes.ik": "kinds",
    "rigc.nodes.ik_chain": "kinds",
    "rigc.nodes.ik_spline": "kinds",
    "rigc.nodes.joint_orient": "kinds",
    "rigc.nodes.jiggle": "kinds",
    "rigc.nodes.dynamic_curves": "kinds",
    "rigc.nodes.meshes": "kinds",
    "rigc.nodes.muscle": "kinds",
    "rigc.nodes.pose_readers": "kinds",
    "rigc.nodes.skin_cluster": "kinds",
    "rigc.nodes.sliding": "kinds",
    "rigc.nodes.symmetry": "kinds",
    "rigc.nodes.mirroring": "kinds",
    "rigc.nodes.transforms": "kinds",
    "rigc.nodes.twist": "kinds",
    "rigc.nodes.space_switch": "kinds",
    # compile
    "rigc.compile.compiler": "compile",
    "rigc.compile.rig_description": "compile",
    "rigc.compile.fuse": "compile",
    "rigc.compile.schedule": "compile",
    "rigc.compile.spec_model": "compile",
    # run
    "rigc.io.bake": "run",
    "rigc.io.kernel_cost": "run",
    "rigc.io.farm": "run",
    "rigc.io.farm_plan": "run",
    "rigc.io.farm_dispatch": "run",
    "rigc.io.farm_pool": "run",
    "rigc.io.farm_worker": "run",
    "rigc.io.bake_job": "run",
    "rigc.io.bake_progress": "run",
    "rigc.io.dask_worker": "run",
    "rigc.io.npz_stream": "run",
    "rigc.io.program_cache": "run",
    "rigc.evaluate.reach": "run",
    "rigc.io.bake_lock": "run",
    # io
    "rigc.io.bvh": "io",
    "rigc.io.bvh_values": "io",
    "rigc.io.gltf_export": "io",
    "rigc.io.gltf_import": "io",
    "rigc.io.gltf_morph_import": "io",
    "rigc.io.shape_entries": "io",
    "rigc.io.usd_import": "io",
    "rigc.io.usd_skin_import": "io",
    "rigc.io.usd_stage": "io",
    "rigc.io.crash_isolated": "io",
    "rigc.io.golden": "io",
    "rigc.io.graph": "io",
    "rigc.io.mdd": "io",
    "rigc.io.render": "io",
    "rigc.io.rigview": "io",
    "rigc.io.local_trs": "io",
    "rigc.io.rotation_keys": "io",
    "rigc.io.sequence": "io",
    "rigc.io.usd_export": "io",
    "rigc.io.usd_loss": "io",
    "rigc.io.match": "io",
    "rigc.io.match_layer": "io",
    "rigc.io.space_match": "io",
    "rigc.editor": "io",
    "rigc.editor.json_schema": "io",
    "rigc.editor.reference": "io",
    "rigc.view": "io",
    "rigc.view.scene": "io",
    "rigc.view.session": "io",
    "rigc.view.server": "io",
    "rigc.view.report": "io",
    # api, commands, cli
    "rigc.api": "api",
    "rigc.commands": "commands",
    "rigc.commands.guard": "commands",
    "rigc.commands.options": "commands",
    "rigc.commands.view": "commands",
    "rigc.commands.interchange": "commands",
    "rigc.commands.schema": "commands",
    "rigc.commands.sculpt_pose": "commands",
    "rigc.commands.weights": "commands",
    "rigc.commands.match": "commands",
    "rigc.cli": "cli",
}


def _modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the rigc package."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _imported(name: str, path: Path, node: ast.AST, modules: dict) -> set[str]:
    """The rigc modules one import statement runs (the module and its packages)."""
    targets: set[str] = set()
    if isinstance(node, ast.Import):
        targets = {a.name for a in node.names}
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            package = name if path.name == "__init__.py" else name.rpartition(".")[0]
            base = package.split(".")[: len(package.split(".")) - node.level + 1]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        targets = {source} | {f"{source}.{a.name}" for a in node.names
                              if f"{source}.{a.name}" in modules}
    out = set()
    for target in targets:
        if target != "rigc" and not target.startswith("rigc."):
            continue
        parts = target.split(".")
        for i in range(1, len(parts) + 1):  # the packages a dotted import runs first
            prefix = ".".join(parts[:i])
            if prefix in modules and not (name + ".").startswith(prefix + "."):
                out.add(prefix)
    return out


def import_graph() -> dict[str, dict[str, int]]:
    """Module -> {imported module: line of the first import}, any depth in the file."""
    modules = _modules()
    graph: dict[str, dict[str, int]] = {}
    for name, path in modules.items():
        edges: dict[str, int] = {}
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in _imported(name, path, node, modules):
                    edges.setdefault(target, node.lineno)
        graph[name] = edges
    return graph


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def test_every_module_has_a_layer():
    modules = set(_modules())
    assert sorted(modules - set(LAYER_OF)) == [], "new modules: add them to LAYER_OF"
    assert sorted(set(LAYER_OF) - modules) == [], "LAYER_OF names modules that do not exist"
    assert set(LAYER_OF.values()) <= set(LAYERS)


def test_every_import_points_down(graph):
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    placed = {m for m in graph if m in LAYER_OF}  # the others fail the test above
    upward = [f"{src} ({LAYER_OF[src]}) line {line} imports {dst} ({LAYER_OF[dst]})"
              for src, edges in graph.items() for dst, line in edges.items()
              if {src, dst} <= placed and rank[LAYER_OF[dst]] > rank[LAYER_OF[src]]]
    assert upward == []


def test_no_import_cycles(graph):
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for dst in sorted(graph[name]):
            if state.get(dst) == 1:
                cycles.append(" -> ".join(path[path.index(dst):] + [dst]))
            elif dst not in state:
                visit(dst, path + [dst])
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert cycles == []


def test_the_graph_sees_imports_inside_functions(graph):
    """The reader itself, on known edges: a lazy import inside a function (rigc.api's
    compile_file) and a package run by a dotted import (rigc.io by rigc.io.atomic)."""
    assert "rigc.compile.compiler" in graph["rigc.api"]
    assert {"rigc.io", "rigc.io.atomic"} <= set(graph["rigc.evaluate.program"])
    assert "rigc.io" not in graph["rigc.io.bake"]  # its own package is not an edge
