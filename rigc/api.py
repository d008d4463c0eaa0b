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


def load(path: str | Path) -> Program:
    """A spec (.yaml/.yml: validated and compiled) or a compiled program (.rigc)."""
    path = Path(path)
    if path.suffix == PROGRAM_SUFFIX:
        import rigc.nodes.all  # noqa: F401  (registers every op type for loading)

        return Program.load(path)
    if path.suffix not in (".yaml", ".yml"):
        raise SpecError(f"'{path}' is neither a spec (.yaml) nor a compiled program (.rigc)",
                        Mark(str(path)))
    from rigc.compile.compiler import compile_file

    return compile_file(path)
