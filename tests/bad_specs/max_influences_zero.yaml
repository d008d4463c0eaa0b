# expect: error: deformers[0].maxInfluences: Input should be greater than or equal to 1
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}
deformers:
  - {type: skinCluster, mesh: m, influences: [a, b], maxInfluences: 0}
