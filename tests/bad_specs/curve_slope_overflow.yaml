# expect: error: key values are too large for their spacing: curve slopes overflow
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  a.rx: {keys: [[0, -1.0e+12], [5.0e-324, 1.0e+12]], tangents: linear}
