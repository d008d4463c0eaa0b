# expect: include '../test_bad_specs.py' escapes the spec's folder
rigc: 1
name: include_escapes
include: [../test_bad_specs.py]
