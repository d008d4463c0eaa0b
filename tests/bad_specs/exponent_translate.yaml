# expect: joints[0] (a).translate[0]: Input should be a valid number (YAML 1.1 reads '1e5' as text: write exponents with a dot, 1.0e5)
rigc: 1
name: bad
joints:
  - {name: a, translate: [1e5, 0, 0]}
