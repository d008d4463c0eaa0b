# expect: 6:12: error: duplicate name 'a' (first defined at line 5)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: a, translate: [1, 0, 0]}
