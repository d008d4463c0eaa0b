# expect: error: joints[0] (a).translate[0]: Input should be a valid number
rigc: 1
name: bad
joints:
  - {name: a, translate: [true, 0, 0]}
