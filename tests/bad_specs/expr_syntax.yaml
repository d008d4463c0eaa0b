# expect: 7:20: error: expected an expression, found ';'
rigc: 1
name: bad
joints:
  - {name: a}
expressions: |
  a.rotateX = (1 + ;
