# expect: 8:3: error: 'b.rotateX' is animated (line 10) and also driven by the expression at line 8
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b}
expressions: |
  b.rotateX = a.rotateX;
animation:
  b.rotateX: {keys: [[1, 0]]}
