# expect: error: meshes[0] (m).tube.ringsPerSegment: Input should be less than or equal to 256
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], ringsPerSegment: 100000000}}
