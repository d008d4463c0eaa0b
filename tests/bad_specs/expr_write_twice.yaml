# expect: 8:3: error: 'a.rotateX' is assigned twice in this block (line 7 and line 8)
rigc: 1
name: bad
joints:
  - {name: a}
expressions: |
  a.rotateX = 1;
  a.rotateX = 2;
