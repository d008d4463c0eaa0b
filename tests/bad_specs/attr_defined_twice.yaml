# expect: error: attribute 'translateX' of 'a' is defined twice
rigc: 1
name: bad
joints:
  - {name: a, attributes: [{name: translateX}]}
