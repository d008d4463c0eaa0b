"""Expression throughput: 1,000 compiled statements over 10,000 frames
(target: the whole batch evaluated in under 1 s).

Run: python -m benchmarks.bench_expr [--quick]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from rigc.errors import Mark
from rigc.expr import compile_block, evaluate_statement

_TEMPLATES = [
    "t{i}.rotateX = s{a}.rotateX * 2 * .9 ;",
    "t{i}.rotateX = (s{a}.rotateX * -2) *.75 + s{b}.rotateY",
    "t{i}.rotateX = clamp(s{a}.rotateZ * 0.5, -45, 45) + sind(s{b}.rotateX) * 10",
    "t{i}.rotateX = s{a}.translateY > 0 ? lerp(s{b}.translateX, s{c}.translateX, .25) "
    ": smoothstep(-1, 1, s{a}.translateX)",
    "t{i}.rotateX = 1 + 0.1 * sin(time * 6.28 + s{a}.rotateX / 57.3) - s{b}.rotateY % 30",
]
_ATTRS = ["rotateX", "rotateY", "rotateZ", "translateX", "translateY"]


def _block(statements: int, sources: int, rng: np.random.Generator) -> str:
    lines = []
    for i in range(statements):
        a, b, c = rng.integers(0, sources, 3)
        lines.append(_TEMPLATES[i % len(_TEMPLATES)].format(i=i, a=a, b=b, c=c))
    return "\n".join(lines)


def run(quick: bool = False) -> dict:
    statements, frames, sources = (100, 1_000, 50) if quick else (1_000, 10_000, 200)
    rng = np.random.default_rng(0)
    text = _block(statements, sources, rng)
    env = {f"s{n}.{a}": rng.uniform(-90, 90, size=frames if (n + k) % 7 else 1)
           for n in range(sources) for k, a in enumerate(_ATTRS)}
    frame = np.arange(1, frames + 1, dtype=np.float64)
    seconds = frame / 24.0

    def slot(node: str, attr: str, mark: Mark) -> str:
        return f"{node}.{attr}"

    start = time.perf_counter()
    compiled = compile_block(text, lambda line, col: Mark("bench", line, col), slot, slot)
    compiled_at = time.perf_counter()
    for st in compiled:
        evaluate_statement(st, env, frame, seconds)
    done = time.perf_counter()
    return {
        "statements": statements,
        "frames": frames,
        "compile_s": compiled_at - start,
        "evaluate_s": done - compiled_at,
        "statement_frames_per_s": statements * frames / (done - compiled_at),
    }


def main() -> None:
    for key, value in run(quick="--quick" in sys.argv).items():
        print(f"{key:26s} {value:,.4g}" if isinstance(value, float) else f"{key:26s} {value}")


if __name__ == "__main__":
    main()
