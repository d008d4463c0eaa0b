# expect: vertex 99 is out of range (the mesh has 6 vertices)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}
deformers:
  - type: blendShape
    mesh: m
    targets: [{name: t, deltas: [[99, 0, 1, 0]]}]
