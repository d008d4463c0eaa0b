# expect: startFrame: Input should be greater than or equal to -1000000
rigc: 1
name: jiggle_start_beyond_bound
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}
deformers:
  - {type: skinCluster, mesh: m, influences: [a, b]}
  - {type: jiggle, mesh: m, startFrame: -1.0e+9}
