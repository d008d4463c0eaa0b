# Scenario 2, a muscle as a skin influence: a bicep lofted through three
# sections, two on the shoulder joint and one just past the elbow on the
# forearm, on the side the elbow bends towards (+Z for a negative rotateY).
# The muscle is an influence of the arm's skin cluster, like a joint (Maya's
# influence object): bending the elbow shortens the bicep, volume
# preservation makes it bulge, and the skin weighted to it swells with it.
# Frame 1 is the rest pose.
rigc: 1
name: bicep_influence
units: cm
fps: 24
frames: "1:48"

joints:
  - {name: shoulder, translate: [0, 140, 0]}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0]}
  - {name: wrist, parent: elbow, translate: [26, 0, 0]}
  - {name: hand, parent: wrist, translate: [8, 0, 0]}

muscles:
  - name: bicep
    sections:
      - {name: bicep_origin, parent: shoulder, translate: [6, 0, 2.2], circle: {radius: 1.2}}
      - {name: bicep_belly, parent: shoulder, translate: [17, 0, 2.1], circle: {radius: 1.7}}
      - {name: bicep_insertion, parent: elbow, translate: [5, 0, 1.6], circle: {radius: 0.9}}
    tessellation: {u: 12, v: 16}

meshes:
  - name: arm_skin
    tube: {along: [shoulder, elbow, wrist, hand], radius: [5, 4, 3, 2.5], ringsPerSegment: 8, sides: 16}

deformers:
  - type: skinCluster
    mesh: arm_skin
    influences: [shoulder, elbow, wrist, hand, bicep]
    weights: auto

animation:
  elbow.rotateY: {keys: [[1, 0], [24, -110], [48, 0]], tangents: auto}
  shoulder.rotateZ: {keys: [[1, 0], [24, 30], [48, 0]], tangents: auto}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 48, 12.5], atol: 1.0e-4}
