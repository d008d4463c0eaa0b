# Walk-cycle basics (scenario 8): a pelvis with two legs built hip -> ankle,
# X down the bone. 25 keyed frames, frame 25 repeating frame 1, so the cycle's
# period is 24 frames; cycle infinity repeats it forever, and the forward
# travel uses cycle-with-offset so the character keeps walking. `tangents:
# cyclic` gives the loop key (frame 1 = frame 25) the slope the repeating
# curve has there, so the body keeps its speed through the loop point
# instead of stopping at it (auto tangents' flat ends).
rigc: 1
name: walk_cycle
units: cm
fps: 24
frames: "1:49"

joints:
  - {name: pelvis, translate: [0, 90, 0]}
  - {name: hip_L, parent: pelvis, translate: [10, -5, 0], jointOrient: [0, 0, -90]}
  - {name: knee_L, parent: hip_L, translate: [42, 0, 0]}
  - {name: ankle_L, parent: knee_L, translate: [40, 0, 0]}
  - {name: hip_R, parent: pelvis, translate: [-10, -5, 0], jointOrient: [0, 0, -90]}
  - {name: knee_R, parent: hip_R, translate: [42, 0, 0]}
  - {name: ankle_R, parent: knee_R, translate: [40, 0, 0]}

meshes:
  - name: leg_L
    tube: {along: [hip_L, knee_L, ankle_L], radius: [7, 5, 4], ringsPerSegment: 6, sides: 10}
  - name: leg_R
    tube: {along: [hip_R, knee_R, ankle_R], radius: [7, 5, 4], ringsPerSegment: 6, sides: 10}

deformers:
  - {type: skinCluster, mesh: leg_L, influences: [hip_L, knee_L, ankle_L]}
  - {type: skinCluster, mesh: leg_R, influences: [hip_R, knee_R, ankle_R]}

animation:
  # body up-down: down after each contact (4, 16), up at passing (7, 19)
  pelvis.translateY:
    keys: [[1, 90], [4, 88.5], [7, 92], [10, 90.5], [13, 90], [16, 88.5], [19, 92], [22, 90.5], [25, 90]]
    tangents: cyclic
    infinity: cycle
  # forward travel: 140 cm per cycle, accumulating
  pelvis.translateZ: {keys: [[1, 0], [25, 140]], tangents: linear, infinity: cycleOffset}
  # legs swing about the hip (local Y is world X here; negative swings forward, +Z)
  hip_L.rotateY: {keys: [[1, -25], [13, 25], [25, -25]], tangents: cyclic, infinity: cycle}
  hip_R.rotateY: {keys: [[1, 25], [13, -25], [25, 25]], tangents: cyclic, infinity: cycle}
  knee_L.rotateY: {keys: [[1, 5], [7, 10], [13, 20], [19, 60], [25, 5]], tangents: cyclic, infinity: cycle}
  knee_R.rotateY: {keys: [[1, 20], [7, 60], [13, 5], [19, 10], [25, 20]], tangents: cyclic, infinity: cycle}

tests:
  golden: {frames: [-11, 1, 4, 7, 10, 13, 16, 19, 22, 25, 31.5, 37, 49, 73, 100], atol: 1.0e-4}
