# expect: error: mesh 'm': tube path segment 0 has zero length
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a}
meshes:
  - {name: m, tube: {along: [a, b]}}
