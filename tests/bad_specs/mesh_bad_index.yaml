# expect: error: 'mesh_bad_index.obj' is not a readable mesh: line 4: face index 4 out of range (the file has 3 vertices)
rigc: 1
name: bad
meshes:
  - {name: m, file: mesh_bad_index.obj}
