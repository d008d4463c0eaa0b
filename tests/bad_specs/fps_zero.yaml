# expect: 4:6: error: fps: Input should be greater than 0
rigc: 1
name: bad
fps: 0
