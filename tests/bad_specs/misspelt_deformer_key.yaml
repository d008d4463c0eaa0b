# expect: deformers[0]: unknown key 'maxInfluence' (did you mean 'maxInfluences'?)
rigc: 1
name: bad
joints:
  - {name: shoulder}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
meshes:
  - name: arm_skin
    tube: {along: [shoulder, elbow]}
deformers:
  - type: skinCluster
    mesh: arm_skin
    influences: [shoulder, elbow]
    weights: auto
    maxInfluence: 2
