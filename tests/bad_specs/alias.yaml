# expect: error: YAML anchors and aliases are not allowed
rigc: 1
name: bad
joints:
  - &j {name: a}
  - *j
