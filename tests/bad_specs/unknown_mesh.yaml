# expect: error: unknown mesh 'skin' (did you mean 'skn'?)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: skn, tube: {along: [a, b]}}
deformers:
  - {type: skinCluster, mesh: skin, influences: [a]}
