# expect: error: pattern 'twist_?' matches no influence (names are case-sensitive)
rigc: 1
name: bad
joints:
  - {name: arm_1}
  - {name: arm_2, parent: arm_1, translate: [5, 0, 0]}
meshes:
  - {name: m, tube: {along: [arm_*], sides: 4}}
deformers:
  - {type: skinCluster, mesh: m, influences: [arm_*, twist_?]}
