# expect: non-finite number
rigc: 1
name: bad
joints:
  - {name: a}
deformers: [{type: skinCluster, mesh: m, influences: [a], weights: {a: .inf}}]
