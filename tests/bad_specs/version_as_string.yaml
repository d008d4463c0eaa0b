# expect: 2:7: error: rigc: Input should be 1
rigc: '1'
name: bad
