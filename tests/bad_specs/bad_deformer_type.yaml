# expect: deformers[0]
rigc: 1
name: bad
deformers:
  - {type: skinClusterr, mesh: m, influences: [a]}
