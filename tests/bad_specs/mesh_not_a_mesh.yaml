# expect: is not a readable mesh
rigc: 1
name: bad
meshes:
  - {name: m, file: not_a_mesh.obj}
