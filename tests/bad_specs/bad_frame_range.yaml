# expect: frames: 'one:ten' is not a frame range 'A:B'
rigc: 1
name: bad
frames: one:ten
