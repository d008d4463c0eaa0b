# expect: 5:5: error: joints[0]: missing required field 'name'
rigc: 1
name: bad
joints:
  - translate: [1, 2, 3]
