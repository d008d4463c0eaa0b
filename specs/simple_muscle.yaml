# Scenario 1, the simple muscle: three circles of radius 1 at y = 0, 2 and 4,
# lofted in that order. The end circles are scaled to 0.1 (an intended shape
# change: its volume loss is kept), then moved apart (the muscle stretches and
# thins) and together and sideways (it shortens, bends and bulges); volume
# preservation holds the rest. The locator `readout` shows the muscle's
# readable attributes through an expression. Frame 1 is the rest pose.
rigc: 1
name: simple_muscle
units: cm
fps: 24
frames: "1:48"

transforms:
  - {name: readout, type: locator}

muscles:
  - name: muscle
    sections:
      - {name: circle1, translate: [0, 0, 0], circle: {radius: 1, normal: y}}
      - {name: circle2, translate: [0, 2, 0], circle: {radius: 1, normal: y}}
      - {name: circle3, translate: [0, 4, 0], circle: {radius: 1, normal: y}}
    tessellation: {u: 16, v: 24}

expressions: |
  readout.translateX = muscle.length;
  readout.translateY = muscle.volume;
  readout.translateZ = muscle.bulge;

animation:
  # frames 1-12: the end circles shrink to 0.1 (in their plane, XZ)
  circle1.scaleX: {keys: [[1, 1], [12, 0.1]]}
  circle1.scaleZ: {keys: [[1, 1], [12, 0.1]]}
  circle3.scaleX: {keys: [[1, 1], [12, 0.1]]}
  circle3.scaleZ: {keys: [[1, 1], [12, 0.1]]}
  # frames 12-24 stretch to 6 units, 24-36 shorten to 3 and slide sideways, 48 back to rest
  circle1.translateY: {keys: [[12, 0], [24, -1], [36, 0.5], [48, 0]]}
  circle3.translateY: {keys: [[12, 4], [24, 5], [36, 3.5], [48, 4]]}
  circle3.translateX: {keys: [[24, 0], [36, 1.5], [48, 0]]}

tests:
  golden: {frames: [1, 6, 12, 18, 24, 30, 36, 42, 48, 12.5], atol: 1.0e-4}
