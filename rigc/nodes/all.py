"""Importing this registers every node kind's op types (needed to load programs)."""

from rigc.nodes import registry

registry.load()
import rigc.compile.hierarchy  # noqa: E402,F401
import rigc.compile.sources  # noqa: E402,F401
