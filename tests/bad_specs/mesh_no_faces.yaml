# expect: error: mesh 'mesh_no_faces.obj' has no faces
rigc: 1
name: bad
meshes:
  - {name: m, file: mesh_no_faces.obj}
