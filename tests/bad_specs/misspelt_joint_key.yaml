# expect: joints[1] (elbow): unknown key 'rotateOrdr' (did you mean 'rotateOrder'?)
rigc: 1
name: bad
joints:
  - {name: shoulder}
  - {name: elbow, parent: shoulder, translate: [30, 0, 0], rotateOrdr: xyz}
