# expect: animation.a.rotateX.keys[0]
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  a.rotateX: {keys: [[1, 0, wobbly]]}
