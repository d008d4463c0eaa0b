# expect: joints[0] (a).translate: Input should be a valid tuple
rigc: 1
name: bad
joints:
  - {name: a, translate: 5}
