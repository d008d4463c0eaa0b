# Scenario 8: a leg built from hip to ankle (X along the bones, knee bending
# about Z) with a rotate-plane IK handle whose pole vector is constrained to
# a locator in front of the knee, and an IK/FK switch: leg_ik.ikBlend goes
# 1 (IK) -> 0 (FK, the joints' own keys) -> 1. The handle has no parent, so
# its translate is the world position the ankle reaches. Frame 1 is the rest
# pose (handle at the ankle, twist 0).
rigc: 1
name: leg_ikfk
units: cm
fps: 24
frames: "1:48"

joints:
  # placed in world space and oriented like Maya's Orient Joint: X at the child,
  # Z (the knee's bend axis) towards world +X; the ball, an end joint, takes
  # the ankle's orientation
  - {name: hip, position: [10, 95, 0], orient: {aim: x, up: z, worldUp: [1, 0, 0]}}
  - {name: knee, parent: hip, position: [10, 50, 3]}
  - {name: ankle, parent: knee, position: [10, 8, 0]}
  - {name: ball, parent: ankle, position: [10, 2, 12]}

transforms:
  - {name: knee_pole, type: locator, translate: [10, 50, 40]}

ik:
  - type: rotatePlane
    name: leg_ik
    startJoint: hip
    endJoint: ankle
    translate: [10, 8, 0]
    poleVector: knee_pole

meshes:
  - name: leg_skin
    tube: {along: [hip, knee, ankle, ball], radius: [8, 5.5, 4, 3], ringsPerSegment: 8, sides: 16}

deformers:
  - type: skinCluster
    mesh: leg_skin
    influences: [hip, knee, ankle, ball]
    weights: {along: [hip, knee, ankle, ball]}

animation:
  # IK: the foot steps forward and up, then back down
  leg_ik.translateY: {keys: [[1, 8], [12, 30], [24, 20], [36, 12], [48, 8]]}
  leg_ik.translateZ: {keys: [[1, 0], [12, 25], [24, 35], [36, 10], [48, 0]]}
  leg_ik.twist: {keys: [[1, 0], [36, 0], [42, 15], [48, 0]]}
  leg_ik.ikBlend: {keys: [[1, 1], [14, 1], [22, 0], [30, 0], [40, 1], [48, 1]], tangents: linear}
  # FK: the joints' own keys (seen while ikBlend is 0)
  hip.rotateZ: {keys: [[1, 0], [26, -50], [48, 0]]}
  knee.rotateZ: {keys: [[1, 0], [26, 70], [48, 0]]}
  knee_pole.translateX: {keys: [[1, 10], [24, 25], [48, 10]]}

tests:
  golden: {frames: [1, 8, 12, 18, 22, 26, 34, 40, 44, 48], atol: 1.0e-4}
