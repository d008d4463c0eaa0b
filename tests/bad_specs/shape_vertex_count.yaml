# expect: target 't': 'shape_vertex_count.obj' has 3 vertices but mesh 'm' has 6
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
    targets: [{name: t, file: shape_vertex_count.obj}]
