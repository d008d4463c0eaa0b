# Scenario 5, a corrective shape driven by a joint: the arm is posed with the
# elbow bent 90 degrees, the skinned mesh is sculpted (the bicep bulges, the
# inner elbow keeps its volume) and the sculpt becomes a bind-space shape
# under the skin cluster, inverted through the skinning at that pose. The
# animator's control drives the elbow by an expression and the elbow's bend
# drives the corrective on with a set-driven key: skin cluster + blend shape +
# driven key + expression. The sculpt file is made by make_shapes.py (in
# this folder). Frame 1 is the rest pose.
rigc: 1
name: elbow_corrective
units: cm
fps: 24
frames: "1:48"

joints:
  - {name: shoulder, translate: [0, 140, 0]}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
  - {name: wrist, parent: elbow, translate: [26, 0, 0]}
  - {name: hand, parent: wrist, translate: [8, 0, 0]}

transforms:
  - name: arm_ctrl
    type: locator
    translate: [30, 150, 0]
    attributes: [{name: elbowBend, default: 0, min: 0, max: 150}]

expressions: |
  elbow.rotateY = -arm_ctrl.elbowBend;

meshes:
  - name: arm_skin
    tube: {along: [shoulder, elbow, wrist, hand], radius: [5, 4, 3, 2.5], ringsPerSegment: 8, sides: 16}

deformers:
  - type: corrective
    name: arm_correctives
    mesh: arm_skin
    targets:
      - {name: bicep_bulge, pose: {arm_ctrl.elbowBend: 90}, sculpt: elbow_corrective_sculpt.obj}
  - type: skinCluster
    mesh: arm_skin
    influences: [shoulder, elbow, wrist, hand]
    weights: auto

drivenKeys:
  - driven: arm_correctives.bicep_bulge
    curves: [{driver: elbow.rotateY, keys: [[0, 0], [-90, 1]], tangents: linear}]

animation:
  arm_ctrl.elbowBend: {keys: [[1, 0], [24, 90], [36, 120], [48, 0]], tangents: auto}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 48, 12.5], atol: 1.0e-4}
