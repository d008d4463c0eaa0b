# Scenario 4: the shoulder. A 12-joint chain from just below the neck,
# through the shoulder, to just before the elbow follows a spline-IK curve
# built through the chain (interpolating, not simplified) and smooth-skinned
# to the clavicle and the upper arm, so the chain follows both.
#
# * Shoulder twist: arm_half is orient-constrained on X only, weighted 50/50
#   between the live arm and its rest copy arm_rest, so it gets half the
#   arm's roll; the course's expression doubles it back, takes 75% and flips
#   the sign because the spline chain's X axes point the other way (back
#   towards the neck; spline twist turns in the sense of each joint's X).
# * Clavicle: a single-joint rotate-plane IK (clav -> clav_end) whose handle
#   is parented under the arm (the main shoulder joint), so the clavicle aims
#   at the shoulder; its pole vector is constrained to clav_pole, a locator
#   under the nearest spine joint, in the neck above the clavicle.
# * Scapula: a copy of the clavicle driver (same orientation) parented under
#   it; clav_half takes half of the clavicle's Y rotation (Y-only, 50/50 with
#   clav_rest) and the scapula counter-rotates by -2 times that. With the
#   pole above, the clavicle's Y axis points up, so its Y rotation is the
#   forward swing that the scapula cancels.
# The spine joints keep world-aligned axes so parent-space numbers read as
# world directions (arm.translateY is up). Frame 1 is the rest pose.
rigc: 1
name: shoulder
units: cm
fps: 24
frames: "1:60"

joints:
  - {name: spine_1, translate: [0, 120, 0]}
  - {name: spine_2, parent: spine_1, translate: [0, 20, 0]}
  - {name: neck, parent: spine_2, translate: [0, 15, 0]}
  # clavicle: X along the bone (to clav_end, at the shoulder), Y towards the
  # pole; its copies aim at clav_end too
  - {name: clav, parent: spine_2, translate: [2, 6, 4], orient: {aim: x, up: y, upObject: clav_pole}}
  - {name: clav_end, parent: clav, position: [16, 149, -1]}
  - {name: scapula, parent: clav}
  - {name: clav_rest, parent: spine_2, translate: [2, 6, 4],
     orient: {aim: x, up: y, upObject: clav_pole, aimAt: clav_end}}
  - {name: clav_half, parent: spine_2, translate: [2, 6, 4],
     orient: {aim: x, up: y, upObject: clav_pole, aimAt: clav_end}}
  # the arm (T pose), its rest copy and its half-twist copy
  - {name: arm, parent: spine_2, translate: [16, 9, -1]}
  - {name: elbow, parent: arm, translate: [28, 0, 0]}
  - {name: wrist, parent: elbow, translate: [25, 0, 0]}
  - {name: arm_rest, parent: spine_2, translate: [16, 9, -1]}
  - {name: arm_half, parent: spine_2, translate: [16, 9, -1]}
  # the spline chain, placed in world space: X axes point back along the
  # chain, towards the neck (aim -x), Z towards world -Z
  - {name: sh_1, parent: spine_2, position: [3, 146, 2], orient: {aim: -x, up: z, worldUp: [0, 0, -1]}}
  - {name: sh_2, parent: sh_1, position: [6.396, 146.963, 1.344]}
  - {name: sh_3, parent: sh_2, position: [9.863, 147.723, 0.801]}
  - {name: sh_4, parent: sh_3, position: [13.378, 148.308, 0.354]}
  - {name: sh_5, parent: sh_4, position: [16.922, 148.745, -0.011]}
  - {name: sh_6, parent: sh_5, position: [20.487, 149.054, -0.305]}
  - {name: sh_7, parent: sh_6, position: [24.065, 149.253, -0.538]}
  - {name: sh_8, parent: sh_7, position: [27.65, 149.355, -0.716]}
  - {name: sh_9, parent: sh_8, position: [31.237, 149.372, -0.846]}
  - {name: sh_10, parent: sh_9, position: [34.827, 149.313, -0.934]}
  - {name: sh_11, parent: sh_10, position: [38.416, 149.187, -0.984]}
  - {name: sh_12, parent: sh_11, position: [42, 149, -1]}

transforms:
  - {name: clav_pole, type: locator, parent: spine_2, translate: [4, 18, 1]}

constraints:
  - {type: orient, driven: arm_half, targets: [arm, arm_rest], axes: [x]}
  - {type: orient, driven: clav_half, targets: [clav, clav_rest], axes: [y]}

ik:
  - type: spline
    name: shoulder_ik
    startJoint: sh_1
    endJoint: sh_12
    curve:
      through: chain
      skin: {influences: [clav, arm], weights: auto}
  - type: rotatePlane
    name: clav_ik
    startJoint: clav
    endJoint: clav_end
    parent: arm
    translate: [0, 0, 0]
    poleVector: clav_pole

expressions: |
  shoulder_ik.twist = (arm_half.rotateX * -2) *.75 ;
  scapula.rotateY = clav_half.rotateY * -2;

meshes:
  - name: shoulder_skin
    tube:
      along: [sh_*, elbow, wrist]
      radius: [3, 3.5, 4.2, 5, 5.6, 6, 6, 5.8, 5.5, 5.2, 4.9, 4.6, 4.4, 3.2]
      ringsPerSegment: 3
      sides: 16
  - name: scapula_plate
    capsule: {radius: 2.5, length: 8, axis: y, center: [9, 143, -7], rings: 4, sides: 10}

deformers:
  - type: skinCluster  # sh_* is the spline chain, sh_1 ... sh_12 in spec order
    mesh: shoulder_skin
    influences: [sh_*, elbow, wrist]
    weights: {along: [sh_*, elbow, wrist]}
  - type: skinCluster
    mesh: scapula_plate
    influences: [scapula]
    weights: {scapula: 1}

animation:
  # up (about Z), forward (negative Y), and twisting (X); the shoulder
  # shrugs up and forward with it, which the clavicle follows
  arm.rotateZ: {keys: [[1, 0], [16, 70], [30, 40], [44, 20], [60, 0]]}
  arm.rotateY: {keys: [[1, 0], [16, 0], [32, -60], [48, -30], [60, 0]]}
  arm.rotateX: {keys: [[1, 0], [20, 40], [36, 90], [50, -70], [60, 0]]}
  arm.translateY: {keys: [[1, 9], [16, 12.5], [36, 10.5], [60, 9]]}
  arm.translateZ: {keys: [[1, -1], [16, -1], [32, 2.5], [60, -1]]}

tests:
  golden: {frames: [1, 8, 16, 24, 30, 36, 44, 50, 56, 60], atol: 1.0e-4}
