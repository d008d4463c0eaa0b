# expect: error: dependency cycle: joint hip -> hip.worldMatrix -> joint knee -> knee.worldMatrix -> locator knee_pole -> knee_pole.worldMatrix -> poleVectorConstraint leg_ik -> leg_ik.poleVectorX -> rotatePlane IK leg_ik -> hip.rotateX -> joint hip
rigc: 1
name: bad
joints:
  - {name: hip, translate: [0, 90, 0]}
  - {name: knee, parent: hip, translate: [0, -45, 3]}
  - {name: ankle, parent: knee, translate: [0, -42, -3]}
transforms:
  # the pole locator hangs under a joint of the chain it steers
  - {name: knee_pole, type: locator, parent: knee, translate: [0, 0, 30]}
ik:
  - {type: rotatePlane, name: leg_ik, startJoint: hip, endJoint: ankle, poleVector: knee_pole}
