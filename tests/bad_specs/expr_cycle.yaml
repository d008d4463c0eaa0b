# expect: 8:3: error: dependency cycle: expression 'a.rotateX = b.rotateX + 1' -> a.rotateX
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b}
expressions: |
  a.rotateX = b.rotateX + 1;
  b.rotateX = a.rotateX * 2;
