# expect: joints[0] (1abc).name: '1abc' is not a valid name
rigc: 1
name: bad
joints:
  - {name: 1abc}
