# expect: 4:6: error: 'twenty' is not a valid int
rigc: 1
name: bad
fps: !!int twenty
