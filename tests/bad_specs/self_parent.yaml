# expect: error: parent cycle: a -> a
rigc: 1
name: bad
joints:
  - {name: a, parent: a}
