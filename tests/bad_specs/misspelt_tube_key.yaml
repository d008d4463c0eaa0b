# expect: meshes[0] (arm_skin).tube: unknown key 'ringPerSegment' (did you mean 'ringsPerSegment'?)
rigc: 1
name: bad
joints:
  - {name: shoulder}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
meshes:
  - name: arm_skin
    tube: {along: [shoulder, elbow], ringPerSegment: 6}
