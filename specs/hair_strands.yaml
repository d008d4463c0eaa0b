# Base-locked hair (issue 21, the course's hair tutorial): 200 dynamic curves of
# 12 segments grow from a scalp patch on a head proxy, their roots stuck to the
# skinned scalp (Maya's follicles) with the point lock at the base. The head
# turns and shakes; the strands swing, fall onto the head (a sphere collider
# slightly inside the head mesh) and settle under gravity. Each strand is a thin
# tube (hair_tube) for export and render. Frame 1 and before: the rest shape,
# strands standing straight up along the scalp's normal.
rigc: 1
name: hair_strands
units: cm
fps: 24
frames: "1:60"

joints:
  - {name: neck, translate: [0, 150, 0]}
  - {name: head, parent: neck, translate: [0, 10, 0]}

meshes:
  - name: head_proxy
    capsule: {radius: 10, length: 1, axis: y, center: [0, 167, 0], rings: 2, sides: 16}
  - name: scalp
    grid: {size: [10, 10], divisions: [5, 5], plane: xz, center: [0, 177.5, 0]}

deformers:
  - {type: skinCluster, mesh: head_proxy, influences: [head]}
  - {type: skinCluster, mesh: scalp, influences: [head]}

dynamicCurves:
  - name: hair
    on: {mesh: scalp, count: 200, length: 12, segments: 12, seed: 1}
    pointLock: base
    stiffness: 20
    damping: 1.5
    drag: 0.5
    startFrame: 1
    colliders:
      - sphere: {node: head, radius: 10.5, offset: [0, 7, 0]}
    tube: {radius: 0.15, sides: 3}

animation:
  # a turn to the left, then a shake (no, no, no), then still
  head.rotateY:
    keys: [[1, 0], [12, 50], [20, 50], [24, 20], [28, 70], [32, 20], [36, 60], [42, 45]]
  head.rotateZ: {keys: [[1, 0], [12, -10], [24, 0]]}
  neck.rotateX: {keys: [[1, 0], [16, 8], [30, -5], [42, 0]]}

tests:
  golden: {frames: [1, 12, 24, 36, 60], atol: 1.0e-4}
