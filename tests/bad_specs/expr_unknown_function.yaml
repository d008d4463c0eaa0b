# expect: 8:27: error: unknown function 'sine' (did you mean 'sin'?)
rigc: 1
name: bad
joints:
  - {name: a}
  - {name: b}
expressions: |
  b.rotateX = a.rotateX * sine(frame);
