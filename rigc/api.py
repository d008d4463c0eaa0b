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
from rigc.evaluate.program import Program, Result  # noqa: F401  (re-exported)

PROGRAM_SUFFIX = ".rigc"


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
    if path.suffix == PROGRAM_SUFFIX:
        _check_program_file(path)
        return Program.load(path)  # imports only the node modules its ops come from
    if path.suffix not in (".yaml", ".yml"):
        raise SpecError(f"'{path}' is neither a spec (.yaml) nor a compiled program (.rigc)",
                        Mark(str(path)))
    if cached:
        from rigc.io import program_cache

        program = program_cache.lookup(path)
        if program is not None:
            return program
    from rigc.compile.compiler import compile_file

    program = compile_file(path)
    if cached:
        program_cache.store(path, program)
    return program


def _check_program_file(path: Path) -> None:
    """A compiled program must be a regular file: np.load would block on a FIFO."""
    from rigc.regular_files import check_regular

    try:
        check_regular(path)
    except FileNotFoundError:
        return  # Program.load words it
    except OSError as exc:
        raise SpecError(f"cannot read '{path}': {exc.strerror or exc}", Mark(str(path))) from None
