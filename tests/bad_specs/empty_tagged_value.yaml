# expect: 3:6: error: '' is not a valid int
rigc: 1
fps: !!int
name: bad
