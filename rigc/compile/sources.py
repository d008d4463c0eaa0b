"""Base values of attributes: the op lives in rigc.ops.sources (a compiled program
loads it without the compiler); re-exported here for rigc.compile.compiler."""

from rigc.ops.sources import AttributeSourcesOp

__all__ = ["AttributeSourcesOp"]
