# Scenario 6, human to beast: one attribute, beast.blend, blends the arm mesh
# into the beast's (a file in the same vertex order, made by make_shapes.py)
# and the skeleton into the beast's proportions (longer bones, a wrist bent
# by its joint orient). The skin cluster skins with the blended skeleton's
# bind matrices, so at the rest pose the output is exactly the blended mesh
# and the skin is never transformed twice. The arm animates while the blend
# runs from 0 (frame 1) to 1 (frame 48).
rigc: 1
name: human_to_beast
units: cm
fps: 24
frames: "1:48"

joints:
  - {name: shoulder, translate: [0, 140, 0]}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
  - {name: wrist, parent: elbow, translate: [26, 0, 0]}
  - {name: hand, parent: wrist, translate: [8, 0, 0]}

meshes:
  - name: arm_skin
    tube: {along: [shoulder, elbow, wrist, hand], radius: [5, 4, 3, 2.5], ringsPerSegment: 8, sides: 16}

deformers:
  - type: humanToBeast
    name: beast
    mesh: arm_skin
    beastMesh: human_to_beast_beast.obj
    joints:
      shoulder: {translate: [0, 150, 0]}
      elbow: {translate: [38, 0, 0]}
      wrist: {translate: [34, 0, 0], jointOrient: [0, 0, -20]}
      hand: {translate: [13, 0, 0]}
  - type: skinCluster
    mesh: arm_skin
    influences: [shoulder, elbow, wrist, hand]
    weights: auto

animation:
  beast.blend: {keys: [[1, 0], [48, 1]], tangents: linear}
  shoulder.rotateZ: {keys: [[1, 0], [16, 40], [32, -20], [48, 10]], tangents: auto}
  elbow.rotateY: {keys: [[1, 0], [24, -80], [48, -30]], tangents: auto}
  wrist.rotateX: {keys: [[1, 0], [24, 45], [48, 0]], tangents: auto}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 48, 12.5], atol: 1.0e-4}
