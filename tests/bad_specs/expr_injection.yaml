# expect: 7:26: error: string literals are not supported
rigc: 1
name: bad
joints:
  - {name: a}
expressions: |
  a.rotateX = __import__('os').system('id');
