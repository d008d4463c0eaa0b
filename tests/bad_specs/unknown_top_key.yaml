# expect: error: unknown key 'joint' (did you mean 'joints'?)
rigc: 1
name: bad
joint: []
