# expect: 6:27: error: unknown parent 'shouldr' (did you mean 'shoulder'?)
rigc: 1
name: bad
joints:
  - {name: shoulder}
  - {name: elbow, parent: shouldr}
