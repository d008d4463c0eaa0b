"""Expressions: `node.attr = expr;` statements in rigc's own language (rigc/expr).

Each statement becomes one op whose inputs are the attributes it reads, so
the DAG edges are exact. An expression *replaces* its target's value: the
target may not also be animated or driven by anything else.
"""

from __future__ import annotations

from rigc.compile.builder import Builder
from rigc.errors import Mark, SpecError
from rigc.nodes.registry import Section
from rigc.ops.expressions import ExpressionOp


def _blocks(value) -> list[tuple[str, tuple]]:
    if value is None:
        return []
    if isinstance(value, str):
        return [(value, ("expressions",))]
    return [(text, ("expressions", i)) for i, text in enumerate(value)]


def drive(value, b: Builder) -> None:
    from rigc.expr import compile_block

    def read(node: str, attr: str, mark: Mark) -> str:
        return b.attr(node, attr, mark)

    def write(node: str, attr: str, mark: Mark) -> str:
        slot = b.attr(node, attr, mark)
        if not b.attr_def(slot).animatable:
            raise SpecError(f"'{node}.{attr}' cannot be written by an expression", mark)
        return slot

    statements = []
    for text, path in _blocks(value):
        for st in compile_block(text, b.doc.source_map(path), read, write):
            b.drive(st.target, f"the expression at line {st.mark.line}", st.mark, blends=False)
            statements.append(st)
    b.state["expressions"] = statements


def lower(value, b: Builder) -> None:
    from rigc.expr.statement import statement_to_record

    for st in b.state.get("expressions", []):
        b.emit(ExpressionOp(label=f"expression '{st.text.strip()}'", inputs=tuple(st.reads),
                            outputs=(st.target,), origin=b.origin(st.mark),
                            statement=statement_to_record(st)))


def mirror(it):
    """A mirrored instance's expressions: renamed (names in the text, by the copy) and
    otherwise unchanged: right for rotations; one that drives a translate channel needs
    its sign flipped by hand."""
    return it.copy


SECTIONS = [Section(name="expressions", annotation=str | list[str] | None, default=lambda: None,
                    drive=drive, lower=lower, mirror=mirror)]
