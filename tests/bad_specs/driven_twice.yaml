# expect: error: 'b.rotateX' has two drivers: the driven keys at line 10 and the expression at line 8
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b}
expressions: |
  b.rotateX = a.rotateX;
drivenKeys:
  - driven: b.rotateX
    curves: [{driver: a.rotateY, keys: [[0, 0], [1, 1]]}]
