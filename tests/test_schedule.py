"""rigc.compile.schedule: a stable topological order; located errors for bad graphs.
Also: compile_file pauses the cyclic garbage collector only while it runs."""

from __future__ import annotations

import gc

import pytest

from rigc.compile.compiler import compile_file
from rigc.compile.schedule import schedule
from rigc.errors import SpecError
from rigc.evaluate.ops import Op


def op(label: str, reads: str = "", writes: str = "", line: int = 1) -> Op:
    return Op(label=label, inputs=tuple(reads.split()), outputs=tuple(writes.split()),
              origin=("s.yaml", line, 1))


def labels(ops) -> list[str]:
    return [o.label for o in ops]


def test_ops_already_in_order_keep_it():
    ops = [op("A", writes="a"), op("B", "a", "b"), op("C", "a b", "c"), op("D", writes="d")]
    assert schedule(ops) == ops


def test_reader_emitted_before_its_writer_moves_after_it():
    ops = [op("C", "b", "c"), op("A", writes="a"), op("B", "a", "b")]
    assert labels(schedule(ops)) == ["A", "B", "C"]


def test_ready_ops_run_in_emission_order():
    # X and Z are ready at once; Y waits for Z. Emission order breaks the tie: X, Z, Y.
    ops = [op("X", writes="x"), op("Y", "z", "y"), op("Z", writes="z"), op("W", "x", "w")]
    assert labels(schedule(ops)) == ["X", "Z", "Y", "W"]


def test_unknown_input_names_the_reader():
    ops = [op("A", writes="a"), op("B", "a q r", "b", line=7)]
    with pytest.raises(SpecError) as err:
        schedule(ops)
    assert err.value.message == "B reads 'q', which nothing computes"
    assert (err.value.mark.line, err.value.mark.col) == (7, 1)


def test_two_writers_are_refused():
    ops = [op("A", writes="a", line=2), op("B", writes="a@base a", line=5)]
    with pytest.raises(SpecError) as err:
        schedule(ops)
    assert err.value.message == "'a' is written by both A (line 2) and B"
    assert err.value.mark.line == 5


def test_cycle_is_described_edge_by_edge():
    ops = [op("A", "c", "a", line=1), op("B", "a", "b", line=2), op("C", "b", "c", line=3)]
    with pytest.raises(SpecError) as err:
        schedule(ops)
    assert err.value.message == "dependency cycle: A -> a -> B -> b -> C -> c -> A"
    assert [m for m, _ in err.value.more] == ["  B reads 'a' (written by A)",
                                              "  C reads 'b' (written by B)",
                                              "  A reads 'c' (written by C)"]


def test_an_op_reading_its_own_output_is_a_cycle():
    with pytest.raises(SpecError, match="dependency cycle: A -> a -> A"):
        schedule([op("A", "a", "a")])


def _spec(tmp_path, name: str, body: str):
    path = tmp_path / name
    path.write_text("rigc: 1\nname: s\n" + body)
    return path


def test_compile_restores_the_collector(tmp_path):
    ok = _spec(tmp_path, "ok.yaml", "joints:\n  - {name: a}\n")
    bad = _spec(tmp_path, "bad.yaml", "joints:\n  - {name: a, parent: nobody}\n")
    assert gc.isenabled()
    compile_file(ok)
    assert gc.isenabled()
    with pytest.raises(SpecError):
        compile_file(bad)
    assert gc.isenabled()
    gc.disable()
    try:
        compile_file(ok)
        assert not gc.isenabled()  # a caller's choice is left as it was
    finally:
        gc.enable()
