# Scenario 3 with rigc's twist node: six twist joints evenly spaced along the
# forearm, the wrist's roll read by swing-twist decomposition (no Euler flips,
# no placeholder joint) and spread linearly: twist_k sits at (7 - k)/6 of the
# forearm and turns by (7 - k)/6 of the roll, so twist_1 (at the wrist) takes
# all of it and twist_6 (nearest the elbow) a sixth. Neighbours differ by a
# sixth of the roll: at 300 degrees each segment twists by 50, and its
# thinnest ring keeps cos^2(25 deg) = 82% of its area (the closed form in
# tests/test_collapse.py). Past 180 degrees the roll keeps turning smoothly
# (frames 45-48). The roll is also the attribute `forearm_twist.twist`, for
# expressions. The course's three-joint version is arm_wrist_twist_node3.yaml.
rigc: 1
name: arm_wrist_twist_node
units: cm
fps: 24
frames: "1:48"

joints:
  - {name: shoulder, translate: [0, 140, 0]}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
  - {name: wrist, parent: elbow, translate: [26, 0, 0]}
  - {name: hand, parent: wrist, translate: [8, 0, 0]}
  - {name: twist_1, parent: elbow, translate: [26, 0, 0]}
  - {name: twist_2, parent: elbow, translate: [21.666666666666668, 0, 0]}
  - {name: twist_3, parent: elbow, translate: [17.333333333333332, 0, 0]}
  - {name: twist_4, parent: elbow, translate: [13, 0, 0]}
  - {name: twist_5, parent: elbow, translate: [8.666666666666666, 0, 0]}
  - {name: twist_6, parent: elbow, translate: [4.333333333333333, 0, 0]}

twist:
  - name: forearm_twist
    driver: wrist
    axis: x
    joints: [twist_1, twist_2, twist_3, twist_4, twist_5, twist_6]
    falloff: linear   # 1, 5/6, 4/6, 3/6, 2/6, 1/6

meshes:
  - name: arm_skin
    tube:
      along: [shoulder, elbow, twist_6, twist_5, twist_4, twist_3, twist_2, twist_1, hand]
      radius: [5, 4, 3.8, 3.7, 3.6, 3.5, 3.4, 3.2, 2.8]
      ringsPerSegment: 4
      sides: 16

deformers:
  - type: skinCluster
    mesh: arm_skin
    influences: [shoulder, elbow, twist_6, twist_5, twist_4, twist_3, twist_2, twist_1, hand]
    weights: {along: [shoulder, elbow, twist_6, twist_5, twist_4, twist_3, twist_2, twist_1, hand]}

animation:
  # rolls of 0, 90, 170, -170 and 300 degrees at frames 1, 12, 24, 36, 48
  wrist.rotateX: {keys: [[1, 0], [12, 90], [24, 170], [36, -170], [48, 300]], tangents: linear}
  elbow.rotateY: {keys: [[1, 0], [24, -45], [48, 0]]}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 44, 45, 48], atol: 1.0e-4}
