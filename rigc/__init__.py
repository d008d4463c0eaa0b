"""rigc: a data-driven character-rig compiler.

A rig is described in YAML, validated into a frozen spec, compiled into a
program of array operations, and evaluated over batches of frames.
"""

__version__ = "0.1.0"
SCHEMA_VERSION = 1
