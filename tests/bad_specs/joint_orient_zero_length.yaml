# expect: error: joint 'a' cannot aim at 'b': they are at the same place
rigc: 1
name: bad
joints:
  - {name: a, translate: [1, 2, 3], orient: {aim: x, up: y}}
  - {name: b, parent: a}
