# expect: error: non-finite number '-.inf'
rigc: 1
name: bad
fps: -.inf
