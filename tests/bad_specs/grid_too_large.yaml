# expect: error: grid divisions are limited to 4096 per side (got [100000000, 100000000])
rigc: 1
name: bad
meshes:
  - {name: m, grid: {divisions: [100000000, 100000000]}}
