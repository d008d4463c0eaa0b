# expect: error: mesh 'mesh_uv_nan.obj' has non-finite UV coordinates
rigc: 1
name: bad
meshes:
  - {name: m, file: mesh_uv_nan.obj}
