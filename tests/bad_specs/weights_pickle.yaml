# expect: error: 'weights_pickle.npz': array 'weights' holds Python objects (rigc never loads pickles)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [10, 0, 0]}
meshes:
  - {name: m, tube: {along: [a, b], ringsPerSegment: 1, sides: 3}}
deformers:
  - {type: skinCluster, mesh: m, influences: [a, b], weights: {file: weights_pickle.npz}}
