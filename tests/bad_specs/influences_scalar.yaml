# expect: deformers[0].influences: Input should be a valid list (write a list: [shoulder])
rigc: 1
name: bad
joints:
  - {name: shoulder}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
meshes:
  - name: arm_skin
    tube: {along: [shoulder, elbow]}
deformers:
  - {type: skinCluster, mesh: arm_skin, influences: shoulder, weights: auto}
