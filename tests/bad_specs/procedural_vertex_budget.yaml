# expect: mesh 'sheet_b' brings the procedural meshes to 18012002 vertices; together they are limited to 16785409
# Each 3000 x 3000 grid (9,006,001 vertices) is legal alone; together they pass the budget
# of one largest grid (4097^2), and the second is refused before the first is built.
rigc: 1
name: procedural_vertex_budget
meshes:
  - {name: sheet_a, grid: {divisions: [3000, 3000]}}
  - {name: sheet_b, grid: {divisions: [3000, 3000]}}
