# expect: error: mapping keys must be plain names
rigc: 1
name: bad
? [a, b]
: 1
