"""Atheris (libFuzzer) harness for the spec loader and schema. On demand, not in CI:

    python tests/fuzz/fuzz_spec.py -atheris_runs=10000

Any bytes go through rigc.spec.loader.load_yaml_text, component/include expansion
(rigc.spec.components.expand_document, as if the spec sat in out/fuzz/) and
rigc.compile.spec_model.validate; only a RigcError may come out (anything else, a hang or
a crash is a finding, and libFuzzer saves the input as crash-*/timeout-* in the
current folder). With no corpus folder given it grows out/fuzz/spec_corpus, seeded
from specs/ and tests/bad_specs/. The file name keeps it out of pytest's collection.
"""

from __future__ import annotations

import sys
from pathlib import Path

import atheris

with atheris.instrument_imports():
    from rigc.errors import RigcError
    from rigc.nodes.mirroring import kind_mirror
    from rigc.spec.components import expand_document
    from rigc.spec.loader import load_yaml_text
    from rigc.compile.spec_model import validate

ROOT = Path(__file__).resolve().parents[2]
SPEC_PATH = ROOT / "out" / "fuzz" / "fuzz.yaml"  # includes resolve beside it (and are missing)


def test_one_input(data: bytes) -> None:
    try:
        validate(expand_document(load_yaml_text(data, "fuzz.yaml"), SPEC_PATH, kind_mirror()))
    except RigcError:
        pass


def corpus_args(argv: list[str]) -> list[str]:
    """argv, plus a scratch corpus and the seed folders when no folder is given."""
    if any(not a.startswith("-") for a in argv[1:]):
        return argv
    scratch = ROOT / "out" / "fuzz" / "spec_corpus"
    scratch.mkdir(parents=True, exist_ok=True)  # libFuzzer writes new inputs to the first folder
    return argv + [str(scratch), str(ROOT / "specs"), str(ROOT / "tests" / "bad_specs")]


if __name__ == "__main__":
    atheris.Setup(corpus_args(sys.argv), test_one_input)
    atheris.Fuzz()
