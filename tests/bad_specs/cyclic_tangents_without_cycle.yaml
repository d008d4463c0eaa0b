# expect: error: cyclic tangents need cycle or cycleOffset infinity (this curve has constant before and constant after)
rigc: 1
name: bad
joints:
  - {name: a}
animation:
  a.rx: {keys: [[0, 0], [5, 10], [10, 0]], tangents: cyclic}
