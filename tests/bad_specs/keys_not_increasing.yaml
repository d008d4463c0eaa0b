# expect: key times must be strictly increasing
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  a.rotateX: {keys: [[5, 0], [3, 1]]}
