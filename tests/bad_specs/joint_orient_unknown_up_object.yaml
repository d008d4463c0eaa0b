# expect: (did you mean 'pole'?)
rigc: 1
name: bad
joints:
  - {name: a, orient: {aim: x, up: y, upObject: poel}}
  - {name: b, parent: a, translate: [1, 0, 0]}
transforms:
  - {name: pole, type: locator, translate: [0, 5, 0]}
