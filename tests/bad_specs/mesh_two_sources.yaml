# expect: a mesh needs exactly one of 'file', 'tube', 'capsule', 'grid' (got file, grid)
rigc: 1
name: bad
meshes:
  - {name: m, file: x.obj, grid: {}}
