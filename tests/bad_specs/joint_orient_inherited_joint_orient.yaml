# expect: error: joint 'b' gives a jointOrient, but the orient of 'a' computes it (write 'orient: false' on it to keep its own)
rigc: 1
name: bad
joints:
  - {name: a, orient: {aim: x, up: y}}
  - {name: b, parent: a, translate: [1, 0, 0], jointOrient: [0, 0, 10]}
