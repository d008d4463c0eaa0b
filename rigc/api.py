"""The Python API the CLI is built on.

    import rigc.api as rigc
    program = rigc.load("specs/arm_fk.yaml")        # or a compiled .rigc
    result = program.evaluate([1, 2, 3], {"wrist.rotateX": 90})
    result.meshes["arm_skin"]     # (F, V, 3) world positions, spec units
    result.matrices["wrist"]      # (F, 4, 4) world matrices, column vectors
"""

from __future__ import annotations

from pathlib import Path

from rigc.errors import SpecError, Mark
from rigc.evaluate.program import PROGRAM_SUFFIX, Program, Result  # noqa: F401  (re-exported)


def animation_layer(path: str | Path):
    """A separate animation file for `load(..., anim=)`: rigc's animation YAML
    (.yaml/.yml), a BVH (.bvh) or a glTF clip (.gltf/.glb, the first clip)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        from rigc.nodes.animation import yaml_layer

        return yaml_layer(path)
    if suffix == ".bvh":
        from rigc.io.bvh import bvh_layer

        return bvh_layer(path)
    if suffix in (".gltf", ".glb"):
        from rigc.io.gltf_import import clip_layer

        return clip_layer(path)
    raise SpecError(f"animation file '{path}' must be .yaml, .bvh, .gltf or .glb", Mark("--anim"))


def load(path: str | Path, anim=None, cached: bool = False) -> Program:
    """A spec (.yaml/.yml: validated and compiled) or a compiled program (.rigc).

    `anim`: a path to an animation file, or a layer from animation_layer();
    its curves replace the spec's own keys on the attributes they name.
    `cached`: reuse the program compiled from this spec before if none of the
    files it read changed (rigc.io.program_cache; `rigc pose` and `rigc bake`).
    """
    path = Path(path)
    if anim is not None:
        if path.suffix not in (".yaml", ".yml"):
            raise SpecError(f"--anim needs a spec (.yaml): '{path}' is compiled; layer the "
                            "animation onto its spec instead", Mark("--anim"))
        from rigc.compile.compiler import compile_file

        layer = animation_layer(anim) if isinstance(anim, (str, Path)) else anim
        return compile_file(path, extra_animation=layer)
    if not cached or path.suffix not in (".yaml", ".yml"):
        from rigc.compile.compiler import program_from_path

        return program_from_path(path)  # a .rigc is loaded, never cached again
    from rigc.io import program_cache

    program = program_cache.lookup(path)
    if program is None:
        # the compiler (pydantic spec models, node kinds) is imported only on a miss: a
        # cached `rigc pose` never pays for it (issue 22's pose latency)
        from rigc.compile.compiler import program_from_path

        program = program_from_path(path)
        program_cache.store(path, program)
    return program

