# expect: error: unknown influence 'elbo' (did you mean 'elbow'?)
rigc: 1
name: bad
joints:
  - {name: shoulder}
  - {name: elbow, parent: shoulder, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [shoulder, elbow]}}
deformers:
  - {type: skinCluster, mesh: m, influences: [shoulder, elbo]}
