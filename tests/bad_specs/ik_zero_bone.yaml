# expect: 9:66: error: zero-length bone knee -> ankle in the chain of IK handle 'leg_ik'
rigc: 1
name: bad
joints:
  - {name: hip, translate: [0, 90, 0]}
  - {name: knee, parent: hip, translate: [0, -45, 3]}
  - {name: ankle, parent: knee}
ik:
  - {type: rotatePlane, name: leg_ik, startJoint: hip, endJoint: ankle}
