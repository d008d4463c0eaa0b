# expect: meshes[0] (body).capsule.length: Input should be greater than 0
rigc: 1
name: bad
joints:
  - {name: root}
meshes:
  - name: body
    capsule: {radius: 1, length: 0}
