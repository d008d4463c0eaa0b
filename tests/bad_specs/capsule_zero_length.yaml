# expect: greater than 0
rigc: 1
name: capsule_zero_length
meshes:
  - name: ball
    capsule: {radius: 10, length: 0}
