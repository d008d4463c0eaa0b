# expect: meshes[0] (m).tube.sides: Input should be a valid integer (YAML 1.1 reads '1e1' as text; write 10)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], sides: 1e1}}
