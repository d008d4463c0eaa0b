# expect: 6:20: error: joints[0] (a).translate[1]: Input should be a valid number
rigc: 1
name: bad
joints:
  - name: a
    translate: [1, x, 3]
