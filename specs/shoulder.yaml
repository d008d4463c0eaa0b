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
  # clavicle: X along the bone, Y towards the pole
  - {name: clav, parent: spine_2, translate: [2, 6, 4], jointOrient: [-6.846861, 19.249975, 12.094757]}
  - {name: clav_end, parent: clav, translate: [15.165751, 0, 0]}
  - {name: scapula, parent: clav}
  - {name: clav_rest, parent: spine_2, translate: [2, 6, 4], jointOrient: [-6.846861, 19.249975, 12.094757]}
  - {name: clav_half, parent: spine_2, translate: [2, 6, 4], jointOrient: [-6.846861, 19.249975, 12.094757]}
  # the arm (T pose), its rest copy and its half-twist copy
  - {name: arm, parent: spine_2, translate: [16, 9, -1]}
  - {name: elbow, parent: arm, translate: [28, 0, 0]}
  - {name: wrist, parent: elbow, translate: [25, 0, 0]}
  - {name: arm_rest, parent: spine_2, translate: [16, 9, -1]}
  - {name: arm_half, parent: spine_2, translate: [16, 9, -1]}
  # the spline chain: X axes point back along the chain, towards the neck
  - {name: sh_1, parent: spine_2, translate: [3, 6, 2], jointOrient: [-180, -10.527804, -164.168313]}
  - {name: sh_2, parent: sh_1, translate: [-3.590337, 0, 0], jointOrient: [-0.633493, -1.810784, 3.429254]}
  - {name: sh_3, parent: sh_2, translate: [-3.590618, 0, 0], jointOrient: [-0.440818, -1.536884, 2.893469]}
  - {name: sh_4, parent: sh_3, translate: [-3.591275, 0, 0], jointOrient: [-0.301156, -1.307404, 2.407696]}
  - {name: sh_5, parent: sh_4, translate: [-3.589447, 0, 0], jointOrient: [-0.211067, -1.135617, 2.069131]}
  - {name: sh_6, parent: sh_5, translate: [-3.590424, 0, 0], jointOrient: [-0.144967, -0.974542, 1.766936]}
  - {name: sh_7, parent: sh_6, translate: [-3.591096, 0, 0], jointOrient: [-0.100804, -0.877423, 1.551916]}
  - {name: sh_8, parent: sh_7, translate: [-3.590865, 0, 0], jointOrient: [-0.067326, -0.764951, 1.357421]}
  - {name: sh_9, parent: sh_8, translate: [-3.589395, 0, 0], jointOrient: [-0.043935, -0.671122, 1.212806]}
  - {name: sh_10, parent: sh_9, translate: [-3.591563, 0, 0], jointOrient: [-0.026196, -0.606079, 1.069084]}
  - {name: sh_11, parent: sh_10, translate: [-3.591559, 0, 0], jointOrient: [-0.013589, -0.542119, 0.976137]}
  - {name: sh_12, parent: sh_11, translate: [-3.588911, 0, 0]}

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
      along: [sh_1, sh_2, sh_3, sh_4, sh_5, sh_6, sh_7, sh_8, sh_9, sh_10, sh_11, sh_12, elbow, wrist]
      radius: [3, 3.5, 4.2, 5, 5.6, 6, 6, 5.8, 5.5, 5.2, 4.9, 4.6, 4.4, 3.2]
      ringsPerSegment: 3
      sides: 16
  - name: scapula_plate
    capsule: {radius: 2.5, length: 8, axis: y, center: [9, 143, -7], rings: 4, sides: 10}

deformers:
  - type: skinCluster
    mesh: shoulder_skin
    influences: [sh_1, sh_2, sh_3, sh_4, sh_5, sh_6, sh_7, sh_8, sh_9, sh_10, sh_11, sh_12, elbow, wrist]
    weights: {along: [sh_1, sh_2, sh_3, sh_4, sh_5, sh_6, sh_7, sh_8, sh_9, sh_10, sh_11, sh_12, elbow, wrist]}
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
