# expect: 4:6: error: fps: Input should be greater than or equal to 0.01
rigc: 1
name: bad
fps: 0
