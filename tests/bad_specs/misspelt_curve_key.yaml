# expect: animation.a.rotateX: unknown key 'tangent' (did you mean 'tangents'?)
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  a.rotateX: {keys: [[1, 0], [2, 1]], tangent: auto}
