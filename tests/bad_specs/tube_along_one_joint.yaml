# expect: error: a tube runs along at least 2 joints; 'along' names 1
rigc: 1
name: bad
joints:
  - {name: arm_1}
  - {name: leg, parent: arm_1, translate: [5, 0, 0]}
meshes:
  - {name: m, tube: {along: [arm_*], sides: 4}}
