# expect: error: parent cycle: a -> c -> b -> a
rigc: 1
name: bad
joints:
  - {name: a, parent: c}
  - {name: b, parent: a}
  - {name: c, parent: b}
