# expect: 6:5: error: joints[0] (a): unknown key 'tranlate'
rigc: 1
name: bad
joints:
  - name: a
    tranlate: [1, 2, 3]
