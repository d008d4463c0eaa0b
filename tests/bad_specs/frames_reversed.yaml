# expect: 4:9: error: frames: frame range '48:1' ends before it starts
rigc: 1
name: bad
frames: '48:1'
