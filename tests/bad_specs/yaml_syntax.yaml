# expect: 6:1: error: YAML syntax error
rigc: 1
name: bad
joints: [
  {name: a}
