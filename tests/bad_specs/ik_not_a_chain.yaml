# expect: 9:67: error: endJoint 'ankle' is not below startJoint 'knee' in the hierarchy
rigc: 1
name: bad
joints:
  - {name: hip, translate: [0, 90, 0]}
  - {name: knee, parent: hip, translate: [0, -45, 3]}
  - {name: ankle, parent: hip, translate: [0, -87, 0]}
ik:
  - {type: rotatePlane, name: leg_ik, startJoint: knee, endJoint: ankle}
