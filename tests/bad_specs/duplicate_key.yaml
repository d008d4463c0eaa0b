# expect: 4:1: error: duplicate key 'name'
rigc: 1
name: bad
name: again
