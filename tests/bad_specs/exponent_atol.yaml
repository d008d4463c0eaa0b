# expect: tests.golden.atol: Input should be a valid number (YAML 1.1 reads '1e-4' as text: write exponents with a dot, 1.0e-4)
rigc: 1
name: bad
joints:
  - {name: a}
tests:
  golden: {frames: [1], atol: 1e-4}
