# expect: joints[0] (a).translate: Input should be a valid list (write a list: [5, ...])
rigc: 1
name: bad
joints:
  - {name: a, translate: 5}
