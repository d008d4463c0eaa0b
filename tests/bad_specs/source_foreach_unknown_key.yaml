# expect: 6:5: error: unknown key 'rnage' in a forEach item (did you mean 'range'?)
rigc: 1
name: bad
joints:
  - forEach: i
    rnage: [1, 3]
    item: {name: "j_${i}"}
