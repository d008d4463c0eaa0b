# expect: 'a.rotateX\n' is not an attribute address 'node.attribute'
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  "a.rotateX\n": {keys: [[1, 0], [2, 1]]}
