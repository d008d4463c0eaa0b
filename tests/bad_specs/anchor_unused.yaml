# expect: 5:5: error: YAML anchors and aliases are not allowed
rigc: 1
name: bad
joints:
  - &shoulder {name: a}
