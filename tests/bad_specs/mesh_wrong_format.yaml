# expect: error: mesh file 'arm.fbx' has unsupported format '.fbx' (expected .obj or .ply)
rigc: 1
name: bad
meshes:
  - {name: m, file: arm.fbx}
