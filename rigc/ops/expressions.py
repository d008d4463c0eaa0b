"""The expression op: one compiled statement (spec: rigc.nodes.expressions; the
language: rigc.expr, imported when the op first runs)."""

from __future__ import annotations

from dataclasses import dataclass

from rigc.evaluate.ops import Op


@dataclass
class ExpressionOp(Op):
    OPCODE = "expression"
    statement: dict = None  # rigc.expr.statement_to_record(...)

    def build_runtime(self):
        from rigc.expr.statement import statement_from_record

        return statement_from_record(self.statement)

    def run(self, env, ctx) -> None:
        from rigc.expr import evaluate_statement

        env[self.outputs[0]] = evaluate_statement(self.state(), env, ctx.frames, ctx.time)
