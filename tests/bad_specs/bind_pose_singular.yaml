# expect: error: a bind matrix is singular
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}
deformers:
  - type: skinCluster
    mesh: m
    influences: [a, b]
    bindPose: {a: [[0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
