# Skin sliding over a muscle during the human-to-beast transformation (scenario 7 on
# scenario 6). The arm of human_to_beast.yaml blends into the beast (mesh and
# skeleton, one attribute: beast.blend) while it animates; a bicep loft on the
# shoulder and elbow grows with the beast (its sections are scaled and pushed out by
# expressions, and keep their volume as the arm stretches). The skin over the bicep
# slides on it: it keeps its rest distance to the muscle while its motion along the
# muscle relaxes toward the skinned skin, so it stays on the flesh instead of
# shearing with the joints. `--set slide.envelope=0` gives the skin without sliding.
rigc: 1
name: beast_sliding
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
      - {name: bicep_insertion, parent: elbow, translate: [4, 0, 1.8], circle: {radius: 0.9}}
    tessellation: {u: 12, v: 16}

expressions: |
  // the beast's bicep: thicker and a little further out, as the beast's arm is
  bicep_origin.scaleY = 1.9 * beast.blend + 1;
  bicep_origin.scaleZ = 1.9 * beast.blend + 1;
  bicep_belly.scaleY = 1.9 * beast.blend + 1;
  bicep_belly.scaleZ = 1.9 * beast.blend + 1;
  bicep_insertion.scaleY = 1.9 * beast.blend + 1;
  bicep_insertion.scaleZ = 1.9 * beast.blend + 1;
  bicep_origin.translateZ = 0.5 * beast.blend + 2.2;
  bicep_belly.translateZ = 0.5 * beast.blend + 2.1;
  bicep_insertion.translateZ = 0.4 * beast.blend + 1.8;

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
  - type: skinSliding
    name: slide
    mesh: arm_skin
    surface: {mesh: bicep_mesh}
    weights: {falloff: {node: bicep_belly, radius: 9, inner: 4}}
    relaxTime: 0.08
    startFrame: 1
    substeps: 2

animation:
  beast.blend: {keys: [[1, 0], [48, 1]], tangents: linear}
  shoulder.rotateZ: {keys: [[1, 0], [16, 40], [32, -20], [48, 10]], tangents: auto}
  elbow.rotateY: {keys: [[1, 0], [24, -80], [48, -30]], tangents: auto}
  wrist.rotateX: {keys: [[1, 0], [24, 45], [48, 0]], tangents: auto}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 48, 12.5], atol: 1.0e-4}
