"""Editor support: the JSON Schema of the spec source format (rigc schema).

The shipped copies live beside this file (rigc.schema.json for specs,
rigc.part.schema.json for included part files); tests/test_schema.py fails
when they are stale.
"""
