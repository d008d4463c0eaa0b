# expect: error: 'mesh_spec_as_mesh.obj' is not a readable mesh
rigc: 1
name: bad
meshes:
  - {name: m, file: mesh_spec_as_mesh.obj}
