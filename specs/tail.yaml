# Dynamic curves on joint chains (issue 21): an 8-joint tail and two ears, each
# driven by a base-locked dynamic curve through its own joints, and skinned.
# The hips trot (bounce and sway) and turn; the head nods and shakes. The tail
# swings behind the turns and sags a little under gravity (low bending stiffness,
# a little pull back to its animated rest shape); the ears are stiffer and flop
# after the head's shakes. A capsule from the hips to the chest keeps the tail
# out of the body. Frames 1 and before are the rest pose (startFrame 1).
rigc: 1
name: tail
units: cm
fps: 24
frames: "1:72"

joints:
  - {name: hips, translate: [0, 60, 0]}
  - {name: chest, parent: hips, translate: [0, 4, 40]}
  - {name: head, parent: chest, translate: [0, 14, 12]}
  # the tail: X along each bone, backwards (-Z) and a little down
  - {name: tail_1, parent: hips, translate: [0, 2, -8], jointOrient: [0, 100, 0]}
  - {name: tail_2, parent: tail_1, translate: [6, 0, 0]}
  - {name: tail_3, parent: tail_2, translate: [6, 0, 0]}
  - {name: tail_4, parent: tail_3, translate: [6, 0, 0]}
  - {name: tail_5, parent: tail_4, translate: [6, 0, 0]}
  - {name: tail_6, parent: tail_5, translate: [6, 0, 0]}
  - {name: tail_7, parent: tail_6, translate: [6, 0, 0]}
  - {name: tail_8, parent: tail_7, translate: [6, 0, 0]}
  # the ears: X up and out from the top of the head
  - {name: ear_L_1, parent: head, translate: [4, 6, -2], jointOrient: [0, 0, 70]}
  - {name: ear_L_2, parent: ear_L_1, translate: [3, 0, 0]}
  - {name: ear_L_3, parent: ear_L_2, translate: [3, 0, 0]}
  - {name: ear_L_4, parent: ear_L_3, translate: [3, 0, 0]}
  - {name: ear_R_1, parent: head, translate: [-4, 6, -2], jointOrient: [0, 0, 110]}
  - {name: ear_R_2, parent: ear_R_1, translate: [3, 0, 0]}
  - {name: ear_R_3, parent: ear_R_2, translate: [3, 0, 0]}
  - {name: ear_R_4, parent: ear_R_3, translate: [3, 0, 0]}

meshes:
  - name: tail_skin
    tube: {along: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8],
           radius: [3, 2.6, 2.2, 1.9, 1.6, 1.3, 1.0, 0.6], ringsPerSegment: 3, sides: 10}
  - name: ear_L
    tube: {along: [ear_L_1, ear_L_2, ear_L_3, ear_L_4], radius: [1.6, 1.4, 1.0, 0.4],
           ringsPerSegment: 3, sides: 8}
  - name: ear_R
    tube: {along: [ear_R_1, ear_R_2, ear_R_3, ear_R_4], radius: [1.6, 1.4, 1.0, 0.4],
           ringsPerSegment: 3, sides: 8}

deformers:
  - type: skinCluster
    mesh: tail_skin
    influences: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    weights: {along: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]}
  - type: skinCluster
    mesh: ear_L
    influences: [ear_L_1, ear_L_2, ear_L_3, ear_L_4]
    weights: {along: [ear_L_1, ear_L_2, ear_L_3, ear_L_4]}
  - type: skinCluster
    mesh: ear_R
    influences: [ear_R_1, ear_R_2, ear_R_3, ear_R_4]
    weights: {along: [ear_R_1, ear_R_2, ear_R_3, ear_R_4]}

dynamicCurves:
  - name: tail_dyn
    chain: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    drive: [tail_1, tail_2, tail_3, tail_4, tail_5, tail_6, tail_7, tail_8]
    stiffness: 400
    startCurveAttract: 0.05
    damping: 2
    drag: 0.2
    startFrame: 1
    colliders:
      - capsule: {from: hips, to: chest, radius: 9}
  - name: ear_L_dyn
    chain: [ear_L_1, ear_L_2, ear_L_3, ear_L_4]
    drive: [ear_L_1, ear_L_2, ear_L_3, ear_L_4]
    stiffness: 3000
    startCurveAttract: 0.3
    damping: 4
    startFrame: 1
  - name: ear_R_dyn
    chain: [ear_R_1, ear_R_2, ear_R_3, ear_R_4]
    drive: [ear_R_1, ear_R_2, ear_R_3, ear_R_4]
    stiffness: 3000
    startCurveAttract: 0.3
    damping: 4
    startFrame: 1

animation:
  # a trot in place: the hips bounce twice a second and sway, and the body turns left
  # then right
  hips.translateY: {keys: [[1, 60], [4, 57], [7, 61], [10, 58], [13, 60]], infinity: cycle}
  hips.rotateY: {keys: [[1, 0], [18, 35], [36, -30], [54, 20], [72, 0]]}
  hips.rotateZ: {keys: [[1, 0], [7, 4], [13, 0], [19, -4], [25, 0]], infinity: cycle}
  # the head nods, then shakes
  head.rotateX: {keys: [[1, 0], [10, 20], [20, -10], [30, 0]]}
  head.rotateY: {keys: [[30, 0], [34, 40], [38, -40], [42, 40], [46, -40], [50, 0]]}

tests:
  golden: {frames: [-5, 1, 6, 12, 18, 24, 30, 36, 42, 48, 60, 72], atol: 1.0e-4}
