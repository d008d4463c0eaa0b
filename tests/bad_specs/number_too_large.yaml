# expect: 5:27: error: number '1.0e+300' is too large (the limit is 1e+12 in magnitude)
rigc: 1
name: bad
joints:
  - {name: a, translate: [1.0e+300, 0, 0]}
