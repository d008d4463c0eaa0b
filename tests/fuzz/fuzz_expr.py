"""Atheris (libFuzzer) harness for the expression language. On demand, not in CI:

    python tests/fuzz/fuzz_expr.py -atheris_runs=10000

Any bytes, as UTF-8 text, go through rigc.expr.compile_block (every `node.attr` resolves to
itself) and each compiled statement is evaluated over four frames: compiling may
raise only SpecError, evaluating only EvalError, and a value that comes out is
finite and has one entry per frame. With no corpus folder given it grows
out/fuzz/expr_corpus, seeded with the expression blocks of the shipped specs.
The file name keeps it out of pytest's collection.
"""

from __future__ import annotations

import sys
from pathlib import Path

import atheris

with atheris.instrument_imports():
    import numpy as np

    from rigc.errors import EvalError, Mark, SpecError
    from rigc.expr import compile_block, evaluate_statement
    from rigc.spec.loader import load_yaml_file

ROOT = Path(__file__).resolve().parents[2]
FRAME = np.array([1.0, 2.5, 12.0, 48.0])
TIME = FRAME / 24.0


def source_map(line: int, col: int) -> Mark:
    return Mark("fuzz", line, col)


def slot(node: str, attr: str, mark: Mark) -> str:
    return f"{node}.{attr}"


def test_one_input(data: bytes) -> None:
    text = data.decode("utf-8", errors="replace")  # keeps the seeds' text as it is
    try:
        statements = compile_block(text, source_map, slot, slot)
    except SpecError:
        return
    env = {s: np.linspace(-2.0, 2.0, len(FRAME)) for st in statements for s in st.reads}
    for st in statements:
        try:
            out = evaluate_statement(st, env, FRAME, TIME)
        except EvalError:
            continue
        assert out.shape == FRAME.shape and np.isfinite(out).all(), (text, out)


def corpus_args(argv: list[str]) -> list[str]:
    """argv, plus a scratch corpus seeded with the specs' expressions when no folder is given."""
    if any(not a.startswith("-") for a in argv[1:]):
        return argv
    scratch = ROOT / "out" / "fuzz" / "expr_corpus"
    scratch.mkdir(parents=True, exist_ok=True)
    for spec in sorted((ROOT / "specs").glob("*.yaml")):
        blocks = load_yaml_file(spec).data.get("expressions")
        for i, block in enumerate([blocks] if isinstance(blocks, str) else blocks or []):
            (scratch / f"seed_{spec.stem}_{i}").write_text(block)
    return argv + [str(scratch)]


if __name__ == "__main__":
    atheris.Setup(corpus_args(sys.argv), test_one_input)
    atheris.Fuzz()
