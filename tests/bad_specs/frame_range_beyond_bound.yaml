# expect: frame range '2000000:2000010' goes beyond frame ±1000000
rigc: 1
name: frame_range_beyond_bound
frames: "2000000:2000010"
joints:
  - {name: root}
