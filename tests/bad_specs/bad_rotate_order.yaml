# expect: joints[0] (a).rotateOrder: Input should be 'xyz', 'yzx', 'zxy', 'xzy', 'yxz' or 'zyx'
rigc: 1
name: bad
joints:
  - {name: a, rotateOrder: xyy}
