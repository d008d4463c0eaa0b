# Space switching: a hand control that follows the world, then the chest, then the
# head, without popping at the switches. `spaceSwitch` gives hand_ctrl an enum `space`
# (0 world, 1 chest, 2 head); each space keeps the offset it has at the rest pose, so
# the hand does not move at bind. The torso sways and turns throughout. At frames 14-20
# the enum runs from world to chest on a curve, so the hand blends between the two
# spaces; at frame 30 it steps to head, and the hand's own keys there were written by
#   rigc match specs/space_switch.yaml --frame 30 --space hand_ctrl --to head -o l.yaml
# so the switch is seamless (its world matrix unchanged to 1e-9).
rigc: 1
name: space_switch
units: cm
fps: 24
frames: "1:40"

joints:
  - {name: hips, position: [0, 100, 0]}
  - {name: chest, parent: hips, position: [0, 130, 0]}
  - {name: head, parent: chest, position: [0, 160, 2]}
  - {name: head_end, parent: head, position: [0, 178, 2]}

transforms:
  - {name: hand_ctrl, type: locator, translate: [28, 118, 22], rotate: [0, 0, -20]}

spaceSwitch:
  - {node: hand_ctrl, spaces: [world, chest, head], attribute: space}

meshes:
  - name: torso
    tube: {along: [hips, chest, head, head_end], radius: [13, 15, 9, 8], ringsPerSegment: 4, sides: 12}
  - name: hand
    capsule: {radius: 3, length: 8, center: [28, 118, 22], rings: 4, sides: 10}

deformers:
  - type: skinCluster
    mesh: torso
    influences: [hips, chest, head, head_end]
    weights: {along: [hips, chest, head, head_end]}
  - type: skinCluster
    mesh: hand
    influences: [hand_ctrl]
    weights: {hand_ctrl: 1}

animation:
  hips.translateX: {keys: [[1, 0], [20, 8], [40, 0]]}
  chest.rotateY: {keys: [[1, 0], [20, 35], [40, -10]]}
  head.rotateX: {keys: [[1, 0], [25, -25], [40, 10]]}
  hand_ctrl.space: {keys: [[1, 0], [14, 0], [20, 1], [29, 1, step], [30, 2, step]], tangents: linear}
  # written by rigc match (see the top): hold at 29, the head space's values at 30
  hand_ctrl.translateX: {keys: [[29.0, 28.0, step], [30.0, 28.0]]}
  hand_ctrl.translateY: {keys: [[29.0, 118.0, step], [30.0, 114.12418821336031]]}
  hand_ctrl.translateZ: {keys: [[29.0, 22.0, step], [30.0, 9.707781322586335]]}
  hand_ctrl.rotateX: {keys: [[29.0, 0.0, step], [30.0, 15.010106133255691]]}
  hand_ctrl.rotateY: {keys: [[29.0, 0.0, step], [30.0, 5.385041995530852]]}
  hand_ctrl.rotateZ: {keys: [[29.0, -20.0, step], [30.0, -19.290049000720877]]}
tests:
  golden: {frames: [1, 10, 14, 17, 20, 29, 30, 35, 40], atol: 1.0e-4}
