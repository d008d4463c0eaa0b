# expect: tests.golden.frames[1]: Input should be less than or equal to 1000000
rigc: 1
name: golden_frame_beyond_bound
joints:
  - {name: root}
tests:
  golden: {frames: [1, 1.0e+9]}
