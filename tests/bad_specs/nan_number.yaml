# expect: 5:27: error: non-finite number '.nan'
rigc: 1
name: bad
joints:
  - {name: a, translate: [.nan, 0, 0]}
