# expect: error: joint 'b' gives both translate and position; position places it in world space, so give one
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a, translate: [1, 0, 0], position: [1, 0, 0]}
