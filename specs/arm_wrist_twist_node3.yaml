# Scenario 3 with rigc's twist distribution and the course's three joints: the
# wrist's roll is read by swing-twist decomposition (no Euler flips, no
# placeholder joint) and spread with the course's multipliers (0.9, 0.5, 0.2).
# arm_wrist_twist_node.yaml is the six-joint version. Inside (-180°, 180°) of pure roll this equals
# arm_wrist_twist.yaml; past 180° it keeps turning smoothly (frames 45-48).
# The extracted roll is also the attribute `forearm_twist.twist`, for expressions.
rigc: 1
name: arm_wrist_twist_node3
units: cm
fps: 24
frames: "1:48"

joints:
  - {name: shoulder, translate: [0, 140, 0]}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
  - {name: wrist, parent: elbow, translate: [26, 0, 0]}
  - {name: hand, parent: wrist, translate: [8, 0, 0]}
  - {name: twist_1, parent: elbow, translate: [19.5, 0, 0]}
  - {name: twist_2, parent: elbow, translate: [13, 0, 0]}
  - {name: twist_3, parent: elbow, translate: [6.5, 0, 0]}

twist:
  - name: forearm_twist
    driver: wrist
    axis: x
    joints: [twist_1, twist_2, twist_3]
    multipliers: [0.9, 0.5, 0.2]

meshes:
  - name: arm_skin
    tube:
      along: [shoulder, elbow, twist_3, twist_2, twist_1, wrist, hand]
      radius: [5, 4, 3.8, 3.6, 3.4, 3.2, 2.8]
      ringsPerSegment: 4
      sides: 16

deformers:
  - type: skinCluster
    mesh: arm_skin
    influences: [shoulder, elbow, twist_3, twist_2, twist_1, wrist, hand]
    weights: {along: [shoulder, elbow, twist_3, twist_2, twist_1, wrist, hand]}

animation:
  # rolls of 0, 90, 170, -170 and 300 degrees at frames 1, 12, 24, 36, 48
  wrist.rotateX: {keys: [[1, 0], [12, 90], [24, 170], [36, -170], [48, 300]], tangents: linear}
  elbow.rotateY: {keys: [[1, 0], [24, -45], [48, 0]]}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 44, 45, 48], atol: 1.0e-4}
