# expect: error: frames: frame range '1:100000000' spans more than 1000000 frames
rigc: 1
name: bad
frames: '1:100000000'
