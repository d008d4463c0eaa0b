# expect: error: attribute 'fkIk': min 1.0 is greater than max 0.0
rigc: 1
name: bad
joints:
  - {name: a, attributes: [{name: fkIk, min: 1, max: 0}]}
