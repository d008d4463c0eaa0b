# expect: error: unknown node 'b'
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  b.rotateX: {keys: [[1, 0]]}
