# expect: error: mesh file 'nothere.obj' not found
rigc: 1
name: bad
meshes:
  - {name: m, file: nothere.obj}
