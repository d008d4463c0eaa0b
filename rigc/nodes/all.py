"""Importing this registers every node kind's op types (needed to load programs)."""

from rigc.nodes import registry

registry.load()
import rigc.ops.sources  # noqa: E402,F401
import rigc.ops.transforms  # noqa: E402,F401
