# expect: constraints[0].axes: Input should be a valid list (write a list: [x])
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a}
  - {name: c, parent: a}
constraints:
  - {type: orient, driven: b, targets: [c], axes: x}
