# expect: 13:12: error: ik[0] (h).curve: a curve needs exactly one of 'through', 'points', 'cvs' (got through, points)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [1, 0, 0]}
  - {name: c, parent: b, translate: [1, 0, 0]}
ik:
  - type: spline
    name: h
    startJoint: a
    endJoint: c
    curve: {through: chain, points: [[0, 0, 0], [2, 0, 0]]}
