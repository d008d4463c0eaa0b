# expect: error: joint 'a' gives both jointOrient and orient; orient computes the jointOrient, so give one
rigc: 1
name: bad
joints:
  - {name: a, jointOrient: [0, 0, 10], orient: {aim: x, up: y}}
  - {name: b, parent: a, translate: [1, 0, 0]}
