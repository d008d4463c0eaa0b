# expect: error: YAML merge keys ('<<') are not allowed
rigc: 1
name: bad
joints:
  - {<<: {name: a}, translate: [1, 0, 0]}
