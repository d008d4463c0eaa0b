# expect: error: key values are too large for their spacing: curve slopes overflow
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  a.rx: {keys: [[1, -1.0e+308], [1.5, 1.0e+308]], tangents: linear}
