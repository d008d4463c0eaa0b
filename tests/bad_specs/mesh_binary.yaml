# expect: error: 'mesh_binary.obj' is not a readable mesh: binary data, not OBJ text
rigc: 1
name: bad
meshes:
  - {name: m, file: mesh_binary.obj}
