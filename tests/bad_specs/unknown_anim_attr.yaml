# expect: 7:3: error: node 'a' has no attribute 'rotateW' (did you mean 'rotate
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  a.rotateW: {keys: [[1, 0]]}
