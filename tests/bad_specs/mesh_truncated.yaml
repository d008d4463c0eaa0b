# expect: error: 'mesh_truncated.ply' is not a readable mesh: PLY data ends inside element 'vertex'
rigc: 1
name: bad
meshes:
  - {name: m, file: mesh_truncated.ply}
