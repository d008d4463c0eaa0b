"""The expression op: one compiled statement (spec: rigc.nodes.expressions; the
language: rigc.expr, imported when the op first runs)."""

from __future__ import annotations

from dataclasses import dataclass

from rigc.evaluate.ops import Op


@dataclass
class ExpressionOp(Op):
    KIND = "expression"
    statement: dict = None  # rigc.expr.statement_to_record(...)

    def run(self, env, ctx) -> None:
        from rigc.expr import evaluate_statement
        from rigc.expr.statement import statement_from_record

        if not hasattr(self, "_stmt"):
            self._stmt = statement_from_record(self.statement)
        env[self.outputs[0]] = evaluate_statement(self._stmt, env, ctx.frames, ctx.time)
