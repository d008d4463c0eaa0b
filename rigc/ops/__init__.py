"""What a compiled program runs: every op class, one module per node kind.

A node kind lives in two places: rigc/nodes/<kind>.py holds its spec model
and its declare/drive/lower phases (pydantic, the builder), and
rigc/ops/<kind>.py the ops it emits. Loading a compiled program imports only
the op modules its records name, so these modules import nothing but numpy,
rigc.evaluate, rigc.kernels, rigc.errors, rigc.expr and each other: never
pydantic, rigc.spec, rigc.compile or rigc.nodes (tests/test_ops_imports.py).
"""
