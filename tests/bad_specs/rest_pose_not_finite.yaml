# expect: 6:12: error: the rest pose of 'b' is not finite
rigc: 1
name: bad
joints:
  - {name: a, scale: [0, 0, 0]}
  - {name: b, parent: a, translate: [10, 0, 0]}
