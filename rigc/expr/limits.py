"""Hard limits on expression blocks, so hostile or runaway input fails fast with a SpecError.

Each bound keeps a cost linear or small: text scanned once, parser recursion and
compiled-tree depth bounded (no RecursionError), and the size of what locals can
inline bounded (no exponential blow-up from `let b = a * a; let c = b * b; ...`).
"""

MAX_TEXT_CHARS = 200_000
"""Longest expression block accepted, in characters."""

MAX_DEPTH = 64
"""Deepest nesting: parenthesis/call/operator nesting while parsing, and depth of the compiled tree."""

MAX_STATEMENTS = 10_000
"""Most statements (assignments and locals) in one block."""

MAX_TOKENS = 10_000
"""Most tokens in one statement."""

MAX_NODES = 10_000
"""Most nodes in one compiled statement, after locals are inlined."""

MAX_BLOCK_NODES = 1_000_000
"""Most nodes in all compiled statements of a block together."""
