# A forward-kinematics arm: shoulder -> elbow -> wrist -> hand, a tube skin
# with automatic weights, the elbow bending and the wrist twisting.
rigc: 1
name: arm_fk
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
    tube: {along: [shoulder, elbow, wrist, hand], radius: [5, 4, 3, 2.5], ringsPerSegment: 6, sides: 12}

deformers:
  - type: skinCluster
    mesh: arm_skin
    influences: [shoulder, elbow, wrist, hand]
    weights: auto

animation:
  shoulder.rotateZ: {keys: [[1, 0], [24, 35], [48, 0]]}
  elbow.rotateY: {keys: [[1, 0], [24, -90], [48, 0]], tangents: auto}
  wrist.rotateX: {keys: [[1, 0], [12, 60], [36, -60], [48, 0]], tangents: spline}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 48, 12.5], atol: 1.0e-4}
