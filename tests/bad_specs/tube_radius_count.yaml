# expect: error: tube radius has 3 values for 2 joints
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], radius: [1, 2, 3]}}
