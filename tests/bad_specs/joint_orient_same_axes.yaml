# expect: aim '-x' and up 'x' must be different axes
rigc: 1
name: bad
joints:
  - {name: a, orient: {aim: -x, up: x}}
