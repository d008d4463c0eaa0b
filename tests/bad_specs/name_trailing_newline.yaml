# expect: joints[1] (b\n).name: 'b\n' is not a valid name
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: "b\n", parent: a}
