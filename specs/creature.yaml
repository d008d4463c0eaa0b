# The capstone (issue 9): one creature from reusable parts.
# * spine: a spline-IK chain (spine_1 -> spine_5) on a curve whose live
#   control points are four locators under the pelvis; the chest above it is
#   world-aligned again, so the arm component's numbers read as directions;
# * arms: ONE component (parts/arm.yaml: clavicle one-bone IK with pole,
#   scapula counter-rotation, spline-IK shoulder chain with twist, forearm
#   twist node, bicep muscle influence), instanced on the left and mirrored;
# * legs: ONE component (parts/leg.yaml: rotate-plane IK with knee pole,
#   ikBlend IK/FK), instanced on the left and mirrored;
# * walk cycle (parts/walk.yaml): frames 1-25, cycle / cycleOffset infinity;
# * belly jiggle on the torso (volume-preserving), and human to beast on the
#   torso: beast.blend 0 (human) .. 1 (a broader, hunched torso, raised
#   shoulders, the head forward), every skin under the chest rebinding to
#   the blended skeleton.
# * elbow correctives (parts/elbow_corrective.yaml): ONE corrective component,
#   instanced on the left and mirrored: a bicep bulge sculpted at the left
#   elbow bent 90° (creature_elbow_sculpt_L.ply), the right side's through the
#   vertex symmetry map of the arm skins, driven on by each elbow's bend.
# * a tail (issue 21): eight joints behind the pelvis driven by a base-locked
#   dynamic curve through them (kept out of the thighs by two capsules), skinned.
# humanToBeast and jiggle maps cannot be mirrored, so the jiggle and the beast
# blend live here at the top level (on the unmirrored torso).
# `python tests/test_creature.py [--corrective]` regenerates the beast torso
# (creature_beast_torso.obj) [and the elbow sculpt, creature_elbow_sculpt_L.ply].
rigc: 1
name: creature
units: cm
fps: 24
frames: "1:73"

include: [parts/arm.yaml, parts/leg.yaml, parts/elbow_corrective.yaml, parts/walk.yaml]

instances:
  - {component: elbow_corrective, suffix: _L, mirror: {plane: yz, replace: [_L, _R]}}
  - {component: arm, suffix: _L, parent: chest, mirror: {plane: yz, replace: [_L, _R]}}
  - {component: leg, suffix: _L, parent: pelvis, mirror: {plane: yz, replace: [_L, _R]}}

joints:
  - {name: pelvis, translate: [0, 98, 0]}
  - {name: spine_1, parent: pelvis, translate: [0, 2, 0], jointOrient: [0, 0, 90]}   # X up
  - {name: spine_2, parent: spine_1, translate: [7.5, 0, 0]}
  - {name: spine_3, parent: spine_2, translate: [7.5, 0, 0]}
  - {name: spine_4, parent: spine_3, translate: [7.5, 0, 0]}
  - {name: spine_5, parent: spine_4, translate: [7.5, 0, 0]}
  - {name: chest, parent: spine_5, translate: [4, 0, 0], jointOrient: [0, 0, -90]}  # world-aligned
  - {name: neck, parent: chest, translate: [0, 15, 0]}
  - {name: head, parent: neck, translate: [0, 12, 0]}
  # the tail: X along each bone, back (-Z) and down
  - {name: tail_1, parent: pelvis, translate: [0, 2, -10], jointOrient: [0, 70, -90]}
  - {name: tail_2, parent: tail_1, translate: [6, 0, 0]}
  - {name: tail_3, parent: tail_2, translate: [6, 0, 0]}
  - {name: tail_4, parent: tail_3, translate: [6, 0, 0]}
  - {name: tail_5, parent: tail_4, translate: [6, 0, 0]}
  - {name: tail_6, parent: tail_5, translate: [6, 0, 0]}
  - {name: tail_7, parent: tail_6, translate: [6, 0, 0]}
  - {name: tail_8, parent: tail_7, translate: [6, 0, 0]}

transforms:
  # the spine curve's control points, a straight line at rest (spine_1 at the start)
  - {name: spine_cv_0, type: locator, parent: pelvis, translate: [0, 2, 0]}
  - {name: spine_cv_1, type: locator, parent: pelvis, translate: [0, 12.5, 0]}
  - {name: spine_cv_2, type: locator, parent: pelvis, translate: [0, 23, 0]}
  - {name: spine_cv_3, type: locator, parent: pelvis, translate: [0, 33.5, 0]}
  - {name: belly_ctl, type: locator, parent: spine_2, translate: [0, 0, 15]}

ik:
  - type: spline
    name: spine_ik
    startJoint: spine_1
    endJoint: spine_5
    curve:
      cvs: [spine_cv_0, spine_cv_1, spine_cv_2, spine_cv_3]

meshes:
  - name: torso
    tube: {along: [spine_1, spine_2, spine_3, spine_4, spine_5, chest, neck],
           radius: [14, 15.5, 16, 15, 14, 12, 5.5], ringsPerSegment: 3, sides: 16, caps: true}
  - name: hips
    capsule: {radius: 11, length: 12, axis: x, center: [0, 96, 0], rings: 4, sides: 12}
  - name: head_skin
    capsule: {radius: 8, length: 6, axis: y, center: [0, 161, 1], rings: 4, sides: 12}
  - name: tail_skin
    tube: {along: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8],
           radius: [4, 3.4, 2.9, 2.4, 2, 1.6, 1.2, 0.6], ringsPerSegment: 3, sides: 10}

deformers:
  - type: humanToBeast
    name: beast
    mesh: torso
    beastMesh: creature_beast_torso.obj
    joints:
      chest: {translate: [8, 0, 0]}
      neck: {translate: [0, 12, 8], jointOrient: [20, 0, 0]}
  - type: skinCluster
    mesh: torso
    influences: [spine_1, spine_2, spine_3, spine_4, spine_5, chest, neck]
    weights: {along: [spine_1, spine_2, spine_3, spine_4, spine_5, chest, neck]}
  - type: jiggle
    name: belly_jiggle
    mesh: torso
    weights: {falloff: {node: belly_ctl, radius: 16}}
    stiffness: 900
    damping: 15
    mass: 1
    gravity: [0, -980, 0]
    maxDisplacement: 3
    preserveVolume: true
    substeps: 2
  - {type: skinCluster, mesh: hips, influences: [pelvis]}
  - {type: skinCluster, mesh: head_skin, influences: [head]}
  - type: skinCluster
    mesh: tail_skin
    influences: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    weights: {along: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]}

dynamicCurves:
  - name: tail_dyn
    chain: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    drive: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    stiffness: 400
    startCurveAttract: 0.05
    damping: 2
    drag: 0.2
    colliders:
      - capsule: {from: hip_L, to: knee_L, radius: 8}
      - capsule: {from: hip_R, to: knee_R, radius: 8}

tests:
  golden: {frames: [1, 7, 13, 19, 37, 61], atol: 1.0e-4}
