# expect: error: dependency cycle: driven keys on a.rotateZ -> a.rotateZ -> expression 'b.rotateZ = a.rotateZ'
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a}
drivenKeys:
  - driven: a.rotateZ
    curves: [{driver: b.rotateZ, keys: [[0, 0], [1, 1]]}]
expressions: |
  b.rotateZ = a.rotateZ;
