# expect: error: mesh 'mesh_nan.obj' has non-finite vertex coordinates (vertex 1)
rigc: 1
name: bad
meshes:
  - {name: m, file: mesh_nan.obj}
