# Volume-preserving fat (scenario 7): a capped torso skinned to pelvis, spine and
# chest; a belly region (a falloff around the belly_ctl locator) jiggles on a
# damped spring as the hips bounce in a walk-like rhythm (keys every 3 frames,
# cycling every 12), sags a little under gravity, and keeps the torso's volume.
# `--set belly_jiggle.envelope=0` gives the mesh without the jiggle.
rigc: 1
name: belly_jiggle
units: cm
fps: 24
frames: "1:48"

joints:
  - {name: pelvis, translate: [0, 95, 0], jointOrient: [0, 0, 90]}   # X up the spine
  - {name: spine, parent: pelvis, translate: [18, 0, 0]}
  - {name: chest, parent: spine, translate: [20, 0, 0]}

transforms:
  - {name: belly_ctl, type: locator, parent: spine, translate: [-2, 0, 16]}

meshes:
  - name: torso
    tube: {along: [pelvis, spine, chest], radius: [15, 17, 14], ringsPerSegment: 6,
           sides: 16, caps: true}

deformers:
  - {type: skinCluster, mesh: torso, influences: [pelvis, spine, chest]}
  - type: jiggle
    name: belly_jiggle
    mesh: torso
    weights: {falloff: {node: belly_ctl, radius: 16}}
    stiffness: 900
    damping: 15
    mass: 1
    gravity: [0, -980, 0]
    maxDisplacement: 3
    startFrame: -23          # one second of pre-roll: the belly has settled by frame 1
    substeps: 2

animation:
  # the hips bounce: down after each contact, up at passing
  pelvis.translateY:
    keys: [[1, 95], [4, 92.5], [7, 97], [10, 94], [13, 95]]
    infinity: cycle
  # a little sway of the hips about the spine's axis and to the side
  pelvis.rotateX: {keys: [[1, -4], [13, 4], [25, -4]], infinity: cycle}
  pelvis.rotateZ: {keys: [[1, 0], [7, 3], [13, 0], [19, -3], [25, 0]], infinity: cycle}

tests:
  golden: {frames: [-30, 1, 4, 7, 10, 12.5, 13, 19, 25, 31, 37, 43, 48], atol: 1.0e-4}
