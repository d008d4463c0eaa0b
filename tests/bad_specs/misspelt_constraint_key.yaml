# expect: constraints[0]: unknown key 'maintainOfset' (did you mean 'maintainOffset'?)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b, parent: a}
  - {name: c, parent: a}
constraints:
  - {type: orient, driven: b, targets: [c], maintainOfset: true}
