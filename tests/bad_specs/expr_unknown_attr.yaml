# expect: 8:15: error: node 'a' has no attribute 'rotX' (did you mean 'rotateX'?)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b}
expressions: |
  b.rotateX = a.rotX * 2;
